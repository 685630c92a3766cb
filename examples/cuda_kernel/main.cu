// cuda_kernel - an app that calls the qbvh16 traversal from its OWN CUDA kernel: the kernel
// makes its camera rays on the device, calls qbvh16::trace() per pixel and writes a depth
// image; the host loads and uploads the scene with DeviceScene and writes a PGM.
//
//   example_cuda_kernel SCENE.qbvh16 OUT.pgm
#include <cstdio>
#include <fstream>
#include <vector>

#include "qbvh16/cuda/device_scene.h"
#include "qbvh16/cuda/device_trace.cuh"

namespace {

constexpr int kWidth = 512, kHeight = 512;

__global__ void depth_kernel(qbvh16::SceneView scene, float3 eye, float radius, float* depth) {
  const int x = blockIdx.x * blockDim.x + threadIdx.x, y = blockIdx.y * blockDim.y + threadIdx.y;
  if (x >= kWidth || y >= kHeight) return;
  qbvh16::Ray ray;
  const float sx = (2.0f * (x + 0.5f) / kWidth - 1.0f) * 0.4f, sy = (1.0f - 2.0f * (y + 0.5f) / kHeight) * 0.4f;
  const float len = sqrtf(sx * sx + sy * sy + 1.0f);
  ray.org[0] = eye.x;
  ray.org[1] = eye.y;
  ray.org[2] = eye.z;
  ray.dir[0] = sx / len;
  ray.dir[1] = sy / len;
  ray.dir[2] = -1.0f / len;
  ray.tmin = 0.0f;
  ray.tmax = __int_as_float(0x7f800000);  // +inf
  const qbvh16::Hit hit = qbvh16::trace(scene, ray, /*any_hit=*/false);
  depth[y * kWidth + x] = hit.prim == qbvh16::kInvalidId ? 0.0f : 1.0f - (hit.t - 2.0f * radius) / (2.0f * radius);
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 3) {
    std::fprintf(stderr, "usage: example_cuda_kernel SCENE.qbvh16 OUT.pgm\n");
    return 2;
  }
  try {
    const qbvh16::cuda::DeviceScene scene = qbvh16::cuda::DeviceScene::load(argv[1]);
    const qbvh16::Scene host = qbvh16::Scene::load(argv[1]);  // for the bounds only
    const qbvh16::FileHeader& h = host.header();
    float radius = 0;
    for (int a = 0; a < 3; ++a) radius = fmaxf(radius, float(0.5 * (h.scene_max[a] - h.scene_min[a])));
    const float3 eye = make_float3(float(0.5 * (h.scene_min[0] + h.scene_max[0])), float(0.5 * (h.scene_min[1] + h.scene_max[1])),
                                   float(0.5 * (h.scene_min[2] + h.scene_max[2])) + 3.0f * radius);
    float* depth = nullptr;
    qbvh16::cuda::check(cudaMalloc(&depth, sizeof(float) * kWidth * kHeight), "cudaMalloc");
    depth_kernel<<<dim3(kWidth / 16, kHeight / 16), dim3(16, 16)>>>(scene.view(), eye, radius, depth);
    qbvh16::cuda::check(cudaGetLastError(), "depth_kernel launch");
    std::vector<float> image(size_t(kWidth) * kHeight);
    qbvh16::cuda::check(cudaMemcpy(image.data(), depth, image.size() * sizeof(float), cudaMemcpyDeviceToHost), "copy");
    cudaFree(depth);
    std::ofstream out(argv[2], std::ios::binary);
    out << "P5\n" << kWidth << " " << kHeight << "\n255\n";
    for (float d : image) out.put(char(static_cast<unsigned char>(fminf(fmaxf(d, 0.0f), 1.0f) * 255.0f)));
  } catch (const std::exception& e) {
    std::fprintf(stderr, "example_cuda_kernel: %s\n", e.what());
    return 2;
  }
  return 0;
}
