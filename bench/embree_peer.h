// embree_peer.h - Embree 3 on the same triangles and rays: the CPU peer of the benchmarks.
//
// The scene is one triangle geometry of the source mesh rounded to float (what any float
// tracer holds), built in one of the two configurations users pick between: high quality
// (RTC_BUILD_QUALITY_HIGH) or compact (RTC_SCENE_FLAG_COMPACT at the default medium quality).
// Memory is what Embree's device memory monitor reports: everything Embree allocated and kept,
// its own vertex and index buffers included, and separately without them.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "import/source_mesh.h"
#include "qbvh16/ray.h"

namespace qbvh16::bench {

enum class EmbreeConfig { High, Compact };
const char* embree_config_name(EmbreeConfig c);

struct EmbreeBuild {
  double build_seconds = 0;
  uint64_t bytes_with_buffers = 0;  // all Embree kept after the build
  uint64_t buffer_bytes = 0;        // its vertex and index buffers (12 bytes a vertex, 12 a triangle)
};

class EmbreeScene {
 public:
  // Builds with `build_threads` TBB threads. Throws std::runtime_error on an Embree error.
  EmbreeScene(const compiler::SourceMesh& mesh, EmbreeConfig config, unsigned build_threads);
  ~EmbreeScene();
  EmbreeScene(const EmbreeScene&) = delete;
  EmbreeScene& operator=(const EmbreeScene&) = delete;

  const EmbreeBuild& build() const { return build_; }

  // Closest hit (or occlusion, any_hit) of every ray on `threads` threads, one ray at a time
  // (rtcIntersect1 / rtcOccluded1, packet = 1) or in packets of 8 consecutive rays
  // (rtcIntersect8 / rtcOccluded8, packet = 8). hits[i].prim is the triangle index or
  // kInvalidId; t is the hit distance (+inf on a miss; for occlusion 0 when occluded).
  void trace(const Ray* rays, Hit* hits, uint64_t count, bool any_hit, int packet, unsigned threads) const;

  static std::string version();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  EmbreeBuild build_;
};

}  // namespace qbvh16::bench
