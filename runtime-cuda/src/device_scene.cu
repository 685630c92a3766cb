// device_scene.cu - upload and the trace kernel of the CUDA runtime.
#include <utility>

#include "qbvh16/cuda/device_scene.h"
#include "qbvh16/cuda/device_trace.cuh"

namespace qbvh16::cuda {
namespace {

constexpr int kBlockSize = 128;

// One kernel per layout: with both inlined into one, each would keep its own traversal stack
// in the thread's local memory.
template <class Layout>
__global__ void trace_kernel(SceneView scene, const Ray* __restrict__ rays, Hit* __restrict__ hits,
                             uint64_t count, bool any_hit) {
  const uint64_t i = uint64_t(blockIdx.x) * blockDim.x + threadIdx.x;
  if (i >= count) return;
  hits[i] = trace_world<Layout>(scene, rays[i], any_hit);  // through the scene frame, if any
}

// The same pointer, moved from the host image to the device copy.
template <class T>
const T* rebase(const T* host, const uint8_t* host_base, const uint8_t* device_base) {
  if (!host) return nullptr;
  return reinterpret_cast<const T*>(device_base + (reinterpret_cast<const uint8_t*>(host) - host_base));
}

}  // namespace

void check(cudaError_t status, const char* what) {
  if (status != cudaSuccess) throw CudaError(std::string(what) + ": " + cudaGetErrorString(status));
}

DeviceScene DeviceScene::upload(const Scene& scene) {
  DeviceScene d;
  d.bytes_ = scene.file_size();
  check(cudaMalloc(&d.memory_, d.bytes_), "cudaMalloc (scene)");
  check(cudaMemcpy(d.memory_, scene.file_bytes(), d.bytes_, cudaMemcpyHostToDevice), "cudaMemcpy (scene)");
  const SceneView& h = scene.view();
  const uint8_t* host_base = scene.file_bytes();
  const auto* device_base = static_cast<const uint8_t*>(d.memory_);
  d.view_ = h;
  d.view_.pairs_q16 = rebase(h.pairs_q16, host_base, device_base);
  d.view_.leaf_decode = rebase(h.leaf_decode, host_base, device_base);
  d.view_.quads = rebase(h.quads, host_base, device_base);
  d.view_.pairs_f32 = rebase(h.pairs_f32, host_base, device_base);
  d.view_.triangles = rebase(h.triangles, host_base, device_base);
  d.view_.leaf_begin = rebase(h.leaf_begin, host_base, device_base);
  d.view_.lattice = rebase(h.lattice, host_base, device_base);
  d.view_.leaf_lattice = rebase(h.leaf_lattice, host_base, device_base);
  d.view_.leaf_wide_begin = rebase(h.leaf_wide_begin, host_base, device_base);
  d.view_.quads_high = rebase(h.quads_high, host_base, device_base);
  return d;
}

DeviceScene DeviceScene::load(const std::string& path) { return upload(Scene::load(path)); }

DeviceScene::DeviceScene(DeviceScene&& o) noexcept
    : memory_(std::exchange(o.memory_, nullptr)), bytes_(std::exchange(o.bytes_, 0)), view_(o.view_) {}

DeviceScene& DeviceScene::operator=(DeviceScene&& o) noexcept {
  if (this != &o) {
    if (memory_) cudaFree(memory_);
    memory_ = std::exchange(o.memory_, nullptr);
    bytes_ = std::exchange(o.bytes_, 0);
    view_ = o.view_;
  }
  return *this;
}

DeviceScene::~DeviceScene() {
  if (memory_) cudaFree(memory_);
}

void DeviceScene::trace(const Ray* device_rays, Hit* device_hits, uint64_t count, bool any_hit,
                        cudaStream_t stream) const {
  if (count == 0) return;
  const uint64_t blocks = (count + kBlockSize - 1) / kBlockSize;
  if (view_.quantized && view_.watertight)
    trace_kernel<WatertightLayout><<<unsigned(blocks), kBlockSize, 0, stream>>>(view_, device_rays, device_hits, count, any_hit);
  else if (view_.quantized)
    trace_kernel<QuantizedLayout><<<unsigned(blocks), kBlockSize, 0, stream>>>(view_, device_rays, device_hits, count, any_hit);
  else
    trace_kernel<FloatLayout><<<unsigned(blocks), kBlockSize, 0, stream>>>(view_, device_rays, device_hits, count, any_hit);
  check(cudaGetLastError(), "trace kernel launch");
}

std::vector<Hit> DeviceScene::trace(const std::vector<Ray>& rays, bool any_hit) const {
  std::vector<Hit> hits(rays.size());
  if (rays.empty()) return hits;
  Ray* d_rays = nullptr;
  Hit* d_hits = nullptr;
  try {
    check(cudaMalloc(&d_rays, rays.size() * sizeof(Ray)), "cudaMalloc (rays)");
    check(cudaMalloc(&d_hits, hits.size() * sizeof(Hit)), "cudaMalloc (hits)");
    check(cudaMemcpy(d_rays, rays.data(), rays.size() * sizeof(Ray), cudaMemcpyHostToDevice), "cudaMemcpy (rays)");
    trace(d_rays, d_hits, rays.size(), any_hit, nullptr);
    check(cudaMemcpy(hits.data(), d_hits, hits.size() * sizeof(Hit), cudaMemcpyDeviceToHost), "cudaMemcpy (hits)");
  } catch (...) {
    cudaFree(d_rays);
    cudaFree(d_hits);
    throw;
  }
  cudaFree(d_rays);
  cudaFree(d_hits);
  return hits;
}

}  // namespace qbvh16::cuda
