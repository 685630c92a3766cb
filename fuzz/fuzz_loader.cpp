// fuzz_loader.cpp - libFuzzer target for the .qbvh16 loader and, for what it accepts, the
// traversal: whatever the bytes, check_file must not crash or read out of bounds, and a file
// it accepts must be traceable (the checks are what make the unchecked traversal safe).
//
// Built by fuzz/run_fuzz.sh with clang's -fsanitize=fuzzer,address,undefined.
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <vector>

#include "qbvh16/detail/crc32.h"
#include "qbvh16/detail/file_check.h"
#include "qbvh16/scene.h"

namespace {

// Most mutations break a checksum and stop at the first check. Every other input is
// re-checksummed first, so that mutations reach the structural checks and the traversal.
std::vector<uint8_t> with_fresh_checksums(const uint8_t* data, size_t size) {
  std::vector<uint8_t> b(data, data + size);
  if (size < sizeof(qbvh16::FileHeader)) return b;
  qbvh16::FileHeader h;
  std::memcpy(&h, b.data(), sizeof h);
  const uint64_t table_end = sizeof h + uint64_t(h.section_count) * sizeof(qbvh16::SectionEntry);
  if (h.section_count == 0 || h.section_count > qbvh16::kMaxSections || table_end > size) return b;
  std::vector<qbvh16::SectionEntry> table(h.section_count);
  std::memcpy(table.data(), b.data() + sizeof h, table.size() * sizeof(qbvh16::SectionEntry));
  for (qbvh16::SectionEntry& e : table)
    if (e.offset <= size && e.size <= size - e.offset) e.crc32 = qbvh16::crc32(b.data() + e.offset, e.size);
  h.header_crc = qbvh16::header_checksum(h, table.data(), uint32_t(table.size()));
  std::memcpy(b.data(), &h, sizeof h);
  std::memcpy(b.data() + sizeof h, table.data(), table.size() * sizeof(qbvh16::SectionEntry));
  return b;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* raw, size_t raw_size) {
  std::vector<uint8_t> fixed;
  const uint8_t* data = raw;
  size_t size = raw_size;
  if (raw_size > 0 && raw[raw_size - 1] % 8 != 0) {
    fixed = with_fresh_checksums(raw, raw_size);
    data = fixed.data();
  }
  try {
    const qbvh16::Scene scene = qbvh16::Scene::from_bytes(data, size, "fuzz");
    const qbvh16::FileHeader& h = scene.header();
    // A fan of rays through the scene's bounds, including axis-parallel ones.
    for (int i = 0; i < 27; ++i) {
      qbvh16::Ray ray{};
      for (int a = 0; a < 3; ++a) {
        const int k = (i / (a == 0 ? 1 : a == 1 ? 3 : 9)) % 3;
        ray.org[a] = float(h.scene_min[a] - 1.0);
        ray.dir[a] = float(k - 1) + float(h.scene_max[a] - h.scene_min[a]) * 0.5f;
      }
      ray.tmax = 1e30f;
      scene.intersect(ray);
      scene.occluded(ray);
      scene.intersect_instance(ray);  // an instanced scene's two levels, or a one-level file's
    }
    // Every hit id's triangle and material: a one-level file's, or each instance's object's
    // (instanced scenes, format 1.5), as many as the checked counts allow.
    for (uint32_t i = 0; i < scene.instance_count() && i < 8; ++i) {
      const qbvh16::SceneView& v = scene.object(scene.instanced() ? scene.instance(i).object : 0).view;
      const uint64_t ids = v.quantized ? 2 * v.primitive_count : v.primitive_count;
      for (uint32_t id = 0; id < ids && id < 64; ++id) {
        scene.world_triangle(i, id);
        scene.material(i, id);  // MaterialIds, or a cluster's entry and palette (ClusterMaterials)
        if (!scene.instanced()) scene.triangle(id);
      }
    }
  } catch (const qbvh16::LoadError&) {
    // Rejected with a reason: the expected outcome for most inputs.
  }
  return 0;
}
