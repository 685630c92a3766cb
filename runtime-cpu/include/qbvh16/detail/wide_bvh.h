// wide_bvh.h - the CPU runtime's four-wide view of a file's binary BVH, built when it loads.
//
// A CPU tests four boxes in one SIMD step (lanes4.h) and walks half as many levels when each
// node holds up to four children, so Scene collapses the file's sibling pairs into nodes of
// four. A child's box is the file's own box, bit for bit (the 16-bit grid coordinates of a
// quantized file, the floats of a float file), and is decoded by the same formula, so a wide
// node admits a ray exactly where the pairs it replaces admit it. The closest hit does not
// depend on the visiting order (spec/qbvh16.md 8.4), so it is the same as the binary
// traversal's, and the GPU's. Any-hit queries keep the binary reference order (8.5).
//
// Cost: 64 bytes per node (quantized) or 112 (float), about a third of a node per leaf: some
// 1.2 bytes per triangle beside a paper-mode file's 15.
#pragma once

#include <cstdint>
#include <vector>

#include "qbvh16/detail/aligned_block.h"
#include "qbvh16/detail/format.h"
#include "qbvh16/detail/scene_view.h"

namespace qbvh16 {

// child[i]: kEmptyNode (no child in lane i), kLeafBit | leaf index, or a wide node index.
// Boxes are lane-major, lo[axis][lane], so that one load gives an axis of four boxes.
struct WideNodeQ16 {
  uint16_t lo[3][4];
  uint16_t hi[3][4];
  NodeInfo child[4];
};

struct WideNodeF32 {
  float lo[3][4];
  float hi[3][4];
  NodeInfo child[4];
};

static_assert(sizeof(WideNodeQ16) == 64, "one cache line");
static_assert(sizeof(WideNodeF32) == 112, "WideNodeF32 size");

struct WideBvh {
  // On huge pages where the system allows (aligned_block.h), as the file image is.
  std::vector<WideNodeQ16, BlockAllocator<WideNodeQ16>> q16;  // quantized files; node 0 is the root
  std::vector<WideNodeF32, BlockAllocator<WideNodeF32>> f32;  // float files; node 0 is the root
  uint64_t bytes() const { return q16.size() * sizeof(WideNodeQ16) + f32.size() * sizeof(WideNodeF32); }
};

// Collapses the checked view's pairs (check_file() has bounded every index and the depth).
WideBvh build_wide_bvh(const SceneView& view);

}  // namespace qbvh16
