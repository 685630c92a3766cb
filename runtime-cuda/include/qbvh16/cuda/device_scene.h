// device_scene.h - the CUDA runtime: a qbvh16 file in GPU memory, traced by the same traversal
// code as the CPU runtime (the kernel, qbvh16/detail/traverse.h), so both return identical hits.
//
//   qbvh16::cuda::DeviceScene scene = qbvh16::cuda::DeviceScene::load("model.qbvh16");
//   scene.trace(device_rays, device_hits, count, /*any_hit=*/false, stream);
//
// Or, from an app's own kernel (see device_trace.cuh):
//   __global__ void shade(qbvh16::SceneView scene, ...) { qbvh16::Hit h = qbvh16::trace(scene, ray, false); }
//   shade<<<...>>>(device_scene.view(), ...);
// where a kernel finds a hit's material with qbvh16::hit_material(scene, h.prim) (decode.h).
#pragma once

#include <cuda_runtime_api.h>

#include <cstdint>
#include <stdexcept>
#include <string>
#include <vector>

#include "qbvh16/detail/file_check.h"
#include "qbvh16/detail/scene_view.h"
#include "qbvh16/ray.h"
#include "qbvh16/scene.h"

namespace qbvh16::cuda {

// A CUDA call failed; what() names the call and CUDA's error string.
class CudaError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct DeviceLoadOptions {
  CheckOptions check;
  // Pinned host memory the upload goes through, in two halves (one filled while the other is
  // copied to the GPU). With the file's own pages released as they are read, this is all the
  // host memory a load holds beyond the checks' per-node bookkeeping, whatever the file's size.
  uint64_t staging_bytes = uint64_t(64) << 20;
};

class DeviceScene {
 public:
  // The file is memory-mapped, checked there (check_file, the CPU runtime's checks) and
  // uploaded in chunks through a bounded pinned buffer: no host copy of the file is made, so a
  // file larger than host memory loads. On the GPU it is one allocation holding the file as it
  // is, sections at their file offsets (64-byte aligned). Throws LoadError (bad file) or
  // CudaError.
  static DeviceScene load(const std::string& path, const DeviceLoadOptions& options = {});
  // A scene the CPU runtime has loaded already, copied as it is.
  static DeviceScene upload(const Scene& scene);

  DeviceScene(DeviceScene&& other) noexcept;
  DeviceScene& operator=(DeviceScene&& other) noexcept;
  DeviceScene(const DeviceScene&) = delete;
  DeviceScene& operator=(const DeviceScene&) = delete;
  ~DeviceScene();

  // Pointers into device memory: pass it by value to a kernel and call qbvh16::trace().
  // One-level files only: an instanced scene's view holds just its instance tree, which the
  // one-level traversal would read as a tree of leaves it does not have, so asking for it
  // throws std::logic_error (use instanced_view() and qbvh16::trace_instances()).
  const SceneView& view() const {
    if (instanced_)
      throw std::logic_error("DeviceScene::view(): an instanced scene; use instanced_view() and trace_instances()");
    return view_;
  }
  uint64_t device_bytes() const { return bytes_; }
  // The pinned staging memory load() used (0 after upload()).
  uint64_t staging_bytes() const { return staging_bytes_; }

  // Traces device_rays[0..count) into device_hits on `stream` (asynchronous). On an instanced
  // scene, the hits without their instances (trace_instances gives them).
  void trace(const Ray* device_rays, Hit* device_hits, uint64_t count, bool any_hit,
             cudaStream_t stream = nullptr) const;
  // Convenience for host data: copies in, traces, copies out (synchronous).
  std::vector<Hit> trace(const std::vector<Ray>& rays, bool any_hit) const;

  // An instanced scene (format 1.5): the two-level traversal (instance_traversal.h), the CPU
  // runtime's code. A one-level file answers as its own instance 0.
  bool instanced() const { return instanced_; }
  // Pointers into device memory (instanced scenes): pass it to a kernel and call
  // qbvh16::trace_instances().
  const InstancedView& instanced_view() const { return instanced_view_; }
  void trace_instances(const Ray* device_rays, InstanceHit* device_hits, uint64_t count, bool any_hit,
                       cudaStream_t stream = nullptr) const;
  std::vector<InstanceHit> trace_instances(const std::vector<Ray>& rays, bool any_hit) const;

 private:
  DeviceScene() = default;
  // Points view_ (and, for an instanced scene, instanced_view_ and the device's object views)
  // at the device copy of the file whose host image started at host_base.
  void rebase_view(const FileCheck& host, const uint8_t* host_base);
  // trace() of an instanced scene: its instance hits, then copied down to Hit records.
  void trace_instances_as_hits(const Ray* device_rays, Hit* device_hits, uint64_t count, bool any_hit,
                               cudaStream_t stream) const;
  // Creates counter_pool_ on the current device.
  void create_counter_pool();

  void* memory_ = nullptr;
  // Where each trace launch takes its ray counter from (stream-ordered allocations, so that
  // launches on several streams at once need nothing shared). The scene's own pool keeps its
  // memory between launches: the default pool hands its memory back to the driver at every
  // synchronization, and allocating the counter from it cost short launches up to a fifth of
  // their time.
  cudaMemPool_t counter_pool_ = nullptr;
  uint64_t bytes_ = 0;
  uint64_t staging_bytes_ = 0;
  SceneView view_;
  bool instanced_ = false;
  void* object_views_ = nullptr;  // device SceneView[object_count] (instanced scenes)
  InstancedView instanced_view_;
};

// Throws CudaError for anything but cudaSuccess.
void check(cudaError_t status, const char* what);

}  // namespace qbvh16::cuda
