// scene.h - the CPU runtime's public interface: load a .qbvh16 file and trace rays against it.
//
//   qbvh16::Scene scene = qbvh16::Scene::load("model.qbvh16");   // throws qbvh16::LoadError
//   qbvh16::Hit hit = scene.intersect(ray);                      // closest hit
//
// A Scene owns one 64-byte-aligned copy of the file and is immutable after loading, so any
// number of threads may trace against it at once.
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "qbvh16/detail/file_buffer.h"
#include "qbvh16/detail/file_check.h"
#include "qbvh16/detail/format.h"
#include "qbvh16/detail/scene_view.h"
#include "qbvh16/ray.h"

namespace qbvh16 {

// The file could not be used; what() names the file and the first problem found.
class LoadError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct Triangle {
  float p[3][3];
};

class Scene {
 public:
  static Scene load(const std::string& path, const CheckOptions& options = {});
  // Takes the bytes of a file; `name` is used in error messages.
  static Scene from_bytes(const void* bytes, uint64_t size, const std::string& name,
                          const CheckOptions& options = {});

  Hit intersect(const Ray& ray) const;  // closest hit
  Hit occluded(const Ray& ray) const;   // any hit: the first one found
  // Traces rays[0..count) into hits, split over `threads` threads (0: all cores). The result
  // does not depend on the thread count.
  void trace(const Ray* rays, Hit* hits, uint64_t count, bool any_hit, unsigned threads) const;

  // The decoded triangle of a hit id, as the traversal intersected it: in the file's local
  // space, which is world space unless the file has a scene frame (kFeatureFrame).
  Triangle triangle(uint32_t id) const;
  // A point of the local space (a corner of triangle()) in world coordinates, in double.
  std::array<double, 3> to_world(const float local[3]) const;
  // Whether hit id `id` names no triangle: the second of a lone quad (quantized modes).
  bool is_absent(uint32_t id) const;
  // The triangle ids a file can return: 2 * primitive_count (quantized) or primitive_count.
  uint64_t id_count() const;

  const FileHeader& header() const { return check_.header; }
  const SceneView& view() const { return check_.view; }
  const std::vector<SectionInfo>& sections() const { return check_.sections; }
  std::string metadata() const;  // the Metadata section's JSON, empty if absent
  // The material of hit id `id` (from MaterialIds or, in a clustered file, ClusterMaterials);
  // 0 in a scene of one material.
  uint32_t material(uint32_t id) const;
  // The MaterialIds section (per primitive), or null: a clustered file stores its materials per
  // cluster instead (material() reads both).
  const uint32_t* material_ids() const { return check_.material_ids; }
  // Hit id -> source triangle index, when the file was compiled with --keep-ids; else null.
  const uint32_t* source_triangle_ids() const { return check_.source_triangle_ids; }
  uint64_t file_size() const { return bytes_.size(); }
  // What the loaded scene holds in memory: the file, which both queries walk as it is.
  uint64_t memory_bytes() const { return bytes_.size(); }
  const uint8_t* file_bytes() const { return bytes_.data(); }
  // The leaf holding primitive `prim` (a quad in the quantized modes, hit id / 2).
  uint32_t leaf_of(uint32_t prim) const;

 private:
  static Scene adopt(FileBuffer bytes, const std::string& name, const CheckOptions& options);

  FileBuffer bytes_;
  FileCheck check_;
};

}  // namespace qbvh16
