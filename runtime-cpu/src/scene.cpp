// scene.cpp - loading and tracing in the CPU runtime.
#include "qbvh16/scene.h"

#include <algorithm>
#include <atomic>
#include <cstring>
#include <thread>

#include "qbvh16/detail/decode.h"
#include "qbvh16/detail/traverse.h"
#include "trace_batch.h"

namespace qbvh16 {
Scene Scene::adopt(FileBuffer bytes, const std::string& name, const CheckOptions& options) {
  Scene scene;
  scene.bytes_ = std::move(bytes);
  scene.check_ = check_file(scene.bytes_.data(), scene.bytes_.size(), options);
  if (!scene.check_.ok()) throw LoadError(check_failure_message(name, scene.check_));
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
// (spec/qbvh16.md 8.5, 8.6b).
Hit Scene::intersect(const Ray& ray) const { return qbvh16::trace(view(), ray, false); }
Hit Scene::occluded(const Ray& ray) const { return qbvh16::trace(view(), ray, true); }

void Scene::trace(const Ray* rays, Hit* hits, uint64_t count, bool any_hit,
                  unsigned threads) const {
  if (threads == 0) threads = std::max(1u, std::thread::hardware_concurrency());
  // Rays are independent, so how they are split changes nothing in the result; small chunks
  // handed out by an atomic counter keep the threads busy when ray costs differ.
  constexpr uint64_t kChunk = 4096;
  // The ray loop built for this processor's instruction set (trace_batch.h): the same hits.
  static const cpu::TraceBatch batch = cpu::chosen_instruction_set().trace;
  std::atomic<uint64_t> next{0};
  auto worker = [&] {
    for (;;) {
      const uint64_t begin = next.fetch_add(kChunk);
      if (begin >= count) return;
      const uint64_t end = std::min(count, begin + kChunk);
      batch(view(), rays, hits, begin, end, any_hit);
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

uint64_t Scene::id_count() const {
  return view().quantized ? 2 * view().primitive_count : view().primitive_count;
}

uint32_t Scene::leaf_of(uint32_t prim) const { return leaf_of_primitive(view(), prim); }

bool Scene::is_absent(uint32_t id) const {
  const SceneView& v = view();
  if (!v.quantized || !(id & 1)) return false;
  return is_lone_primitive(v, leaf_of(id / 2), id / 2);
}

uint32_t Scene::material(uint32_t id) const {
  if (id >= id_count()) throw std::out_of_range("triangle id " + std::to_string(id) + " out of range");
  return hit_material(view(), id);
}

Triangle Scene::triangle(uint32_t id) const {
  if (id >= id_count()) throw std::out_of_range("triangle id " + std::to_string(id) + " out of range");
  const SceneView& v = view();
  Triangle out{};
  if (!v.quantized) {
    std::memcpy(out.p, v.triangles[id].v, sizeof out.p);
    return out;
  }
  const uint32_t q = id / 2;
  const uint32_t leaf = leaf_of(q);
  const int corners[2][3] = {{0, 1, 2}, {0, 2, 3}};
  for (int k = 0; k < 3; ++k) decode_quad_vertex(v, leaf, q, corners[id & 1][k], out.p[k]);
  return out;
}

std::array<double, 3> Scene::to_world(const float local[3]) const {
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
