// pathtrace_cuda.cu - the passes as one CUDA kernel launch each: one thread per pixel, calling
// the same sample_pixel() as the CPU threads. Built with the CUDA runtime's flags (-fmad=false,
// IEEE division and square root, no flush to zero), which is what makes the sums equal the
// CPU's to the bit.
#include <cuda_runtime_api.h>

#include "pathtrace.h"
#include "qbvh16/cuda/device_scene.h"
#include "qbvh16/cuda/device_trace.cuh"

namespace qbvh16::pathtrace {
namespace {

constexpr int kBlockX = 16, kBlockY = 8;  // 128 threads: four warps of two rows of 16 pixels

__global__ void pass_kernel(SceneView scene, Params params, uint32_t pass, float* sum,
                            unsigned long long* rays) {
  const int x = int(blockIdx.x) * kBlockX + int(threadIdx.x);
  const int y = int(blockIdx.y) * kBlockY + int(threadIdx.y);
  uint32_t count = 0;
  if (x < params.width && y < params.height) {
    const Sample smp = sample_pixel(scene, params, x, y, pass);
    float* px = &sum[3 * (size_t(y) * size_t(params.width) + size_t(x))];
    for (int c = 0; c < 3; ++c) px[c] = px[c] + smp.rgb[c];
    count = smp.rays;
  }
  // Ray count: summed over the warp (every lane takes part, inside the image or not), then one
  // atomic per warp.
  for (int offset = 16; offset > 0; offset /= 2) count += __shfl_down_sync(0xFFFFFFFFu, count, offset);
  const unsigned lane = (threadIdx.y * kBlockX + threadIdx.x) % 32;
  if (lane == 0) atomicAdd(rays, (unsigned long long)count);
}

// Device memory freed on every path out, exceptions included.
template <class T>
struct DeviceBuffer {
  T* ptr = nullptr;
  explicit DeviceBuffer(size_t count) { cuda::check(cudaMalloc(&ptr, count * sizeof(T)), "cudaMalloc"); }
  ~DeviceBuffer() { cudaFree(ptr); }
  DeviceBuffer(const DeviceBuffer&) = delete;
  DeviceBuffer& operator=(const DeviceBuffer&) = delete;
};

struct Event {
  cudaEvent_t e = nullptr;
  Event() { cuda::check(cudaEventCreate(&e), "cudaEventCreate"); }
  ~Event() { cudaEventDestroy(e); }
  Event(const Event&) = delete;
  Event& operator=(const Event&) = delete;
};

}  // namespace

RenderResult render_cuda(const Scene& scene, const Params& params, int passes) {
  RenderResult result;
  int device = 0;
  cuda::check(cudaGetDevice(&device), "cudaGetDevice");
  cudaDeviceProp prop{};
  cuda::check(cudaGetDeviceProperties(&prop, device), "cudaGetDeviceProperties");
  result.device = std::string("CUDA: ") + prop.name;

  const cuda::DeviceScene device_scene = cuda::DeviceScene::upload(scene);
  const size_t pixels = size_t(params.width) * size_t(params.height);
  DeviceBuffer<float> sum(3 * pixels);
  DeviceBuffer<unsigned long long> rays(1);
  cuda::check(cudaMemset(sum.ptr, 0, 3 * pixels * sizeof(float)), "cudaMemset");

  const dim3 block(kBlockX, kBlockY);
  const dim3 grid(unsigned((params.width + kBlockX - 1) / kBlockX), unsigned((params.height + kBlockY - 1) / kBlockY));
  Event start, stop;
  for (int pass = 0; pass < passes; ++pass) {
    cuda::check(cudaMemset(rays.ptr, 0, sizeof(unsigned long long)), "cudaMemset");
    cuda::check(cudaEventRecord(start.e), "cudaEventRecord");
    pass_kernel<<<grid, block>>>(device_scene.view(), params, uint32_t(pass), sum.ptr, rays.ptr);
    cuda::check(cudaGetLastError(), "pass_kernel launch");
    cuda::check(cudaEventRecord(stop.e), "cudaEventRecord");
    cuda::check(cudaEventSynchronize(stop.e), "pass_kernel");
    float ms = 0.0f;
    cuda::check(cudaEventElapsedTime(&ms, start.e, stop.e), "cudaEventElapsedTime");
    result.pass_ms.push_back(ms);
    unsigned long long count = 0;
    cuda::check(cudaMemcpy(&count, rays.ptr, sizeof count, cudaMemcpyDeviceToHost), "copy ray count");
    result.pass_rays.push_back(count);
  }
  result.sum.resize(3 * pixels);
  cuda::check(cudaMemcpy(result.sum.data(), sum.ptr, 3 * pixels * sizeof(float), cudaMemcpyDeviceToHost), "copy image");
  return result;
}

}  // namespace qbvh16::pathtrace
