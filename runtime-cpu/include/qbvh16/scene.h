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

  // The same queries with the instance of each hit (format 1.5). Every file answers them: a
  // one-level file is its own instance 0. On an instanced scene the Hit forms above give the
  // same hits without saying whose, so they fit code that needs only distances.
  InstanceHit intersect_instance(const Ray& ray) const;
  InstanceHit occluded_instance(const Ray& ray) const;
  void trace(const Ray* rays, InstanceHit* hits, uint64_t count, bool any_hit, unsigned threads) const;

  // An instanced scene (kFeatureInstances): objects (one-level files inside this one) placed by
  // instances. The accessors below that take a bare hit id (triangle, material, is_absent,
  // id_count, leaf_of, to_world) are for one-level files and throw std::logic_error on an
  // instanced one; the two that take an instance serve both.
  bool instanced() const { return check_.view.instanced; }
  uint32_t instance_count() const { return instanced() ? check_.header.leaf_count : 1; }
  uint32_t object_count() const { return instanced() ? uint32_t(check_.objects.size()) : 1; }
  const InstanceRecord& instance(uint32_t i) const;    // instanced scenes only
  const FileCheck& object(uint32_t k) const;           // object k's header, sections and view
  // The triangle of hit id `id` of instance `instance` in world coordinates, in double: its
  // decoded corners moved by the object's frame and the instance's transform.
  std::array<std::array<double, 3>, 3> world_triangle(uint32_t instance, uint32_t id) const;
  uint32_t material(uint32_t instance, uint32_t id) const;
  // What the two-level traversal reads (instanced scenes): valid while the Scene lives.
  InstancedView instanced_view() const;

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
  // The checks' result: views of the file (and of an instanced scene's objects) into it.
  const FileCheck& file_check() const { return check_; }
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

  // The one-level view of instance `instance`'s object (of the file itself if one-level).
  const SceneView& object_view_of(uint32_t instance) const;
  void require_one_level(const char* what) const;

  FileBuffer bytes_;
  FileCheck check_;
  std::vector<SceneView> object_views_;  // instanced scenes: check_.objects' views, in order
};

}  // namespace qbvh16
