// scene.cpp - loading and tracing in the CPU runtime.
#include "qbvh16/scene.h"

#include <algorithm>
#include <atomic>
#include <cstring>
#include <thread>

#include "qbvh16/detail/decode.h"
#include "qbvh16/detail/instance_traversal.h"
#include "qbvh16/detail/traverse.h"
#include "trace_batch.h"

namespace qbvh16 {
Scene Scene::adopt(FileBuffer bytes, const std::string& name, const CheckOptions& options) {
  Scene scene;
  scene.bytes_ = std::move(bytes);
  scene.check_ = check_file(scene.bytes_.data(), scene.bytes_.size(), options);
  if (!scene.check_.ok()) throw LoadError(check_failure_message(name, scene.check_));
  for (const FileCheck& object : scene.check_.objects) scene.object_views_.push_back(object.view);
  return scene;
}

Scene Scene::from_bytes(const void* bytes, uint64_t size, const std::string& name,
                        const CheckOptions& options) {
  return adopt(FileBuffer::copy(bytes, size), name, options);
}

Scene Scene::load(const std::string& path, const CheckOptions& options) {
  return adopt(FileBuffer::read(path), path, options);
}

// Both queries walk the file's tree as it is, wide nodes or pairs, by the kernel's traversal,
// the code the CUDA runtime runs: the same hits, and for any-hit queries the reference order
// (spec/qbvh16.md 8.5, 8.6b). An instanced scene walks its two levels (instance_traversal.h).
Hit Scene::intersect(const Ray& ray) const {
  if (instanced()) {
    const InstanceHit h = intersect_instance(ray);
    return Hit{h.t, h.u, h.v, h.prim};
  }
  return qbvh16::trace(view(), ray, false);
}
Hit Scene::occluded(const Ray& ray) const {
  if (instanced()) {
    const InstanceHit h = occluded_instance(ray);
    return Hit{h.t, h.u, h.v, h.prim};
  }
  return qbvh16::trace(view(), ray, true);
}

namespace {

// A one-level hit as its file's instance 0.
InstanceHit as_instance_hit(const Hit& h) { return InstanceHit{h.t, h.u, h.v, h.prim, h.prim == kInvalidId ? kInvalidId : 0}; }

// Runs batch(begin, end) over [0, count) on `threads` threads (0: all cores). Rays are
// independent, so how they are split changes nothing in the result; small chunks handed out by
// an atomic counter keep the threads busy when ray costs differ.
template <class Batch>
void parallel_batches(uint64_t count, unsigned threads, const Batch& batch) {
  if (threads == 0) threads = std::max(1u, std::thread::hardware_concurrency());
  constexpr uint64_t kChunk = 4096;
  std::atomic<uint64_t> next{0};
  auto worker = [&] {
    for (;;) {
      const uint64_t begin = next.fetch_add(kChunk);
      if (begin >= count) return;
      batch(begin, std::min(count, begin + kChunk));
    }
  };
  const unsigned n = unsigned(std::min<uint64_t>(threads, (count + kChunk - 1) / kChunk));
  if (n <= 1) {
    worker();
    return;
  }
  std::vector<std::thread> pool;
  for (unsigned t = 0; t < n; ++t) pool.emplace_back(worker);
  for (std::thread& t : pool) t.join();
}

// The ray loops built for this processor's instruction set (trace_batch.h): the same hits.
const cpu::InstructionSet& chosen_batches() {
  static const cpu::InstructionSet set = cpu::chosen_instruction_set();
  return set;
}

}  // namespace

InstanceHit Scene::intersect_instance(const Ray& ray) const {
  if (!instanced()) return as_instance_hit(qbvh16::trace(view(), ray, false));
  return trace_instances(instanced_view(), ray, false);
}
InstanceHit Scene::occluded_instance(const Ray& ray) const {
  if (!instanced()) return as_instance_hit(qbvh16::trace(view(), ray, true));
  return trace_instances(instanced_view(), ray, true);
}

void Scene::trace(const Ray* rays, Hit* hits, uint64_t count, bool any_hit, unsigned threads) const {
  if (instanced()) {
    const InstancedView v = instanced_view();
    const auto batch = chosen_batches().trace_instances;
    parallel_batches(count, threads, [&](uint64_t begin, uint64_t end) {
      InstanceHit chunk[256];
      for (uint64_t b = begin; b < end; b += 256) {
        const uint64_t n = std::min<uint64_t>(256, end - b);
        batch(v, rays + b, chunk, 0, n, any_hit);
        for (uint64_t i = 0; i < n; ++i) hits[b + i] = Hit{chunk[i].t, chunk[i].u, chunk[i].v, chunk[i].prim};
      }
    });
    return;
  }
  const auto batch = chosen_batches().trace;
  parallel_batches(count, threads, [&](uint64_t begin, uint64_t end) { batch(view(), rays, hits, begin, end, any_hit); });
}

void Scene::trace(const Ray* rays, InstanceHit* hits, uint64_t count, bool any_hit, unsigned threads) const {
  if (instanced()) {
    const InstancedView v = instanced_view();
    const auto batch = chosen_batches().trace_instances;
    parallel_batches(count, threads, [&](uint64_t begin, uint64_t end) { batch(v, rays, hits, begin, end, any_hit); });
    return;
  }
  const auto batch = chosen_batches().trace;
  parallel_batches(count, threads, [&](uint64_t begin, uint64_t end) {
    Hit chunk[256];
    for (uint64_t b = begin; b < end; b += 256) {
      const uint64_t n = std::min<uint64_t>(256, end - b);
      batch(view(), rays + b, chunk, 0, n, any_hit);
      for (uint64_t i = 0; i < n; ++i) hits[b + i] = as_instance_hit(chunk[i]);
    }
  });
}

InstancedView Scene::instanced_view() const {
  if (!instanced()) throw std::logic_error("instanced_view: a one-level file");
  return qbvh16::instanced_view(check_, object_views_.data());
}

const InstanceRecord& Scene::instance(uint32_t i) const {
  if (!instanced()) throw std::logic_error("instance: a one-level file has no instance records");
  if (i >= instance_count()) throw std::out_of_range("instance " + std::to_string(i) + " out of range");
  return check_.instances[i];
}

const FileCheck& Scene::object(uint32_t k) const {
  if (k >= object_count()) throw std::out_of_range("object " + std::to_string(k) + " out of range");
  return instanced() ? check_.objects[k] : check_;
}

const SceneView& Scene::object_view_of(uint32_t instance) const {
  if (instance >= instance_count()) throw std::out_of_range("instance " + std::to_string(instance) + " out of range");
  return instanced() ? object_views_[check_.instances[instance].object] : view();
}

void Scene::require_one_level(const char* what) const {
  if (instanced())
    throw std::logic_error(std::string(what) + ": an instanced scene's hit ids are per instance (use the instance forms)");
}

namespace {

uint64_t id_count_of(const SceneView& v) { return v.quantized ? 2 * v.primitive_count : v.primitive_count; }

void check_id(const SceneView& v, uint32_t id) {
  if (id >= id_count_of(v)) throw std::out_of_range("triangle id " + std::to_string(id) + " out of range");
}

// The decoded triangle of hit id `id` of a one-level view, in its local space.
Triangle decoded_triangle(const SceneView& v, uint32_t id) {
  check_id(v, id);
  Triangle out{};
  if (!v.quantized) {
    std::memcpy(out.p, v.triangles[id].v, sizeof out.p);
    return out;
  }
  const uint32_t q = id / 2;
  const uint32_t leaf = leaf_of_primitive(v, q);
  const int corners[2][3] = {{0, 1, 2}, {0, 2, 3}};
  for (int k = 0; k < 3; ++k) decode_quad_vertex(v, leaf, q, corners[id & 1][k], out.p[k]);
  return out;
}

}  // namespace

uint64_t Scene::id_count() const {
  require_one_level("id_count");
  return id_count_of(view());
}

uint32_t Scene::leaf_of(uint32_t prim) const {
  require_one_level("leaf_of");
  return leaf_of_primitive(view(), prim);
}

bool Scene::is_absent(uint32_t id) const {
  require_one_level("is_absent");
  const SceneView& v = view();
  if (!v.quantized || !(id & 1)) return false;
  return is_lone_primitive(v, leaf_of(id / 2), id / 2);
}

uint32_t Scene::material(uint32_t id) const {
  require_one_level("material");
  return material(0, id);
}

uint32_t Scene::material(uint32_t instance, uint32_t id) const {
  const SceneView& v = object_view_of(instance);
  check_id(v, id);
  return hit_material(v, id);
}

Triangle Scene::triangle(uint32_t id) const {
  require_one_level("triangle");
  return decoded_triangle(view(), id);
}

std::array<std::array<double, 3>, 3> Scene::world_triangle(uint32_t instance, uint32_t id) const {
  const SceneView& v = object_view_of(instance);
  const Triangle t = decoded_triangle(v, id);
  std::array<std::array<double, 3>, 3> out;
  for (int k = 0; k < 3; ++k) {
    double object_point[3];
    point_to_world(v, t.p[k], object_point);
    if (!instanced()) {
      for (int a = 0; a < 3; ++a) out[k][a] = object_point[a];
      continue;
    }
    const InstanceRecord& inst = check_.instances[instance];
    for (int a = 0; a < 3; ++a)
      out[k][a] = double(inst.to_world[a][0]) * object_point[0] + double(inst.to_world[a][1]) * object_point[1] +
                  double(inst.to_world[a][2]) * object_point[2] + double(inst.to_world[a][3]);
  }
  return out;
}

std::array<double, 3> Scene::to_world(const float local[3]) const {
  require_one_level("to_world");
  std::array<double, 3> w;
  point_to_world(view(), local, w.data());
  return w;
}

std::string Scene::metadata() const {
  return check_.metadata ? std::string(reinterpret_cast<const char*>(check_.metadata),
                                       size_t(check_.metadata_size))
                         : std::string();
}

}  // namespace qbvh16
