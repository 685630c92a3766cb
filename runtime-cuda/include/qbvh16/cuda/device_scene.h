// device_scene.h - the CUDA runtime: a qbvh16 file in GPU memory, traced by the same
// traversal code as the CPU runtime (qbvh16/traverse.h), so both return identical hits.
//
//   qbvh16::cuda::DeviceScene scene = qbvh16::cuda::DeviceScene::load("model.qbvh16");
//   scene.trace(device_rays, device_hits, count, /*any_hit=*/false, stream);
//
// Or, from an app's own kernel (see device_trace.cuh):
//   __global__ void shade(qbvh16::SceneView scene, ...) { qbvh16::Hit h = qbvh16::trace(scene, ray, false); }
//   shade<<<...>>>(device_scene.view(), ...);
#pragma once

#include <cuda_runtime_api.h>

#include <cstdint>
#include <stdexcept>
#include <string>
#include <vector>

#include "qbvh16/ray.h"
#include "qbvh16/scene.h"
#include "qbvh16/detail/scene_view.h"

namespace qbvh16::cuda {

// A CUDA call failed; what() names the call and CUDA's error string.
class CudaError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

class DeviceScene {
 public:
  // The file is checked on the host (the CPU runtime's check_file, via Scene), then uploaded
  // as it is: one allocation, one copy, sections at their file offsets (64-byte aligned).
  static DeviceScene upload(const Scene& scene);
  static DeviceScene load(const std::string& path);

  DeviceScene(DeviceScene&& other) noexcept;
  DeviceScene& operator=(DeviceScene&& other) noexcept;
  DeviceScene(const DeviceScene&) = delete;
  DeviceScene& operator=(const DeviceScene&) = delete;
  ~DeviceScene();

  // Pointers into device memory: pass it by value to a kernel and call qbvh16::trace().
  const SceneView& view() const { return view_; }
  uint64_t device_bytes() const { return bytes_; }

  // Traces device_rays[0..count) into device_hits on `stream` (asynchronous).
  void trace(const Ray* device_rays, Hit* device_hits, uint64_t count, bool any_hit,
             cudaStream_t stream = nullptr) const;
  // Convenience for host data: copies in, traces, copies out (synchronous).
  std::vector<Hit> trace(const std::vector<Ray>& rays, bool any_hit) const;

 private:
  DeviceScene() = default;
  void* memory_ = nullptr;
  uint64_t bytes_ = 0;
  SceneView view_;
};

// Throws CudaError for anything but cudaSuccess.
void check(cudaError_t status, const char* what);

}  // namespace qbvh16::cuda
