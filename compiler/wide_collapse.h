// wide_collapse.h - an N-wide BVH from the binary SAH tree, by the SAH-optimal collapse of
// Ylitie, Karras and Laine, "Efficient Incoherent Ray Traversal on GPUs Through Compressed
// Wide BVHs" (HPG 2017, section 3.1), and the child boxes of each wide node quantized to 8 bits
// in the node's own frame, rounded outward (the wide-node layout of issue 14).
//
// Each wide node takes as children up to `width` roots of subtrees cut from the binary tree
// below it; a child is a leaf (at most `max_leaf` primitives, a contiguous range of the binary
// tree's order) or another wide node. Which binary nodes become wide nodes, leaves or are
// skipped over is chosen by dynamic programming over the binary tree so that the SAH cost
//   sum over wide nodes of area * node_cost + sum over leaves of area * primitives * primitive_cost
// is minimal among all such collapses of this binary tree, instead of by taking levels blindly.
// The binary tree should be built with leaves of one primitive (or few): the collapse can only
// merge, never split, the binary leaves.
#pragma once

#include <cstdint>
#include <vector>

#include "aabb.h"
#include "sah_builder.h"

namespace qbvh16::compiler {

constexpr uint32_t kMaxWideWidth = 8;

struct CollapseOptions {
  uint32_t width = 8;    // children per wide node, 2..kMaxWideWidth
  unsigned threads = 1;  // the result is the same for every count
  // Primitives per leaf. The compiler's default is 6 (compile.h): on armadillo at 3.3M
  // triangles, width 8, leaves of up to 4, 6 and 8 quads gave 15.28, 14.38 and 13.92
  // bytes/triangle at speeds within this CPU's noise of each other (2 threads, interleaved
  // medians of 5: diffuse 1.03x and 0.98x of 4's, shadow 0.99x, camera 0.92x and 0.97x).
  uint32_t max_leaf = 4;
  // SAH costs of visiting a node (its `width` boxes tested together) and of testing one quad.
  // Only their ratio matters. Ylitie et al. use 0.3; here 0.1 costs no measurable speed and
  // gives fewer, fuller leaves, so smaller files: armadillo at 3.3M triangles, width 8, leaves of
  // up to 4 quads, 2 CPU threads, interleaved medians of 5: 15.91 against 17.70 bytes/triangle
  // (0.3), camera 0.97x, diffuse 1.01x, shadow 0.98x of 0.3's speed (16.46 at 0.2, 15.82 at
  // 0.05). At 832k triangles 0.1 had 0.96x of 0.3's diffuse speed (16.3 against 17.9 B/tri).
  double node_cost = 1.0;
  double primitive_cost = 0.1;
};

struct WideChild {
  Aabb box;
  bool leaf = false;
  uint32_t index = 0;  // leaf: first primitive in WideTree::order; inner: wide node index
  uint32_t count = 0;  // leaf: primitives (1..max_leaf)
};

// The node's frame: child box coordinates are origin[a] + float(q) * scale[a], q in 0..255,
// scale[a] = 2^exponent[a] (decode_box_coordinate, spec/qbvh16/detail/decode.h), each child's
// q rounded outward so that the decoded box holds the child's box.
struct WideFrame {
  float origin[3] = {0, 0, 0};
  int8_t exponent[3] = {0, 0, 0};
  float scale(int a) const;
};

struct QuantizedChildBox {
  uint8_t lo[3], hi[3];
};

struct WideBuildNode {
  Aabb box;  // union of the children's boxes
  uint32_t child_count = 0;
  WideChild child[kMaxWideWidth];
  WideFrame frame;
  QuantizedChildBox q[kMaxWideWidth];
};

struct WideTree {
  std::vector<WideBuildNode> nodes;  // node 0 is the root; a node's inner children consecutive, after it
  std::vector<uint32_t> order;       // primitive indices, leaf by leaf (the binary tree's order)
  double sah_cost = 0;               // of the collapse, in units of the root's area
  uint32_t depth = 0;                // wide levels, root = 1
  uint64_t leaf_count = 0;
};

// Deterministic: the same binary tree and options give the same wide tree. Throws
// std::invalid_argument for options out of range or a binary leaf larger than max_leaf.
WideTree collapse_wide(const Bvh& binary, const CollapseOptions& options);
// The same, consuming the binary tree: its order moves into the result (no copy is held at
// the collapse, the compile's peak of memory) and its nodes are freed.
WideTree collapse_wide(Bvh&& binary, const CollapseOptions& options);

// The frame of a node whose children lie in `box`: origin = box.lo, and per axis the smallest
// power of two whose 255 steps from the origin reach box.hi in float decode. Children's boxes
// then quantize outward (quantize_child_box).
WideFrame wide_frame(const Aabb& box);
QuantizedChildBox quantize_child_box(const WideFrame& frame, const Aabb& child);
// The decoded box of q in frame, as every reader computes it.
Aabb decode_child_box(const WideFrame& frame, const QuantizedChildBox& q);

// The same collapse of a tree built in chunks (sah_builder.h, ChunkedBuild), holding one
// chunk's binary tree at a time: the result is collapse_wide's of the whole tree, node for
// node. Each chunk is built twice, once to learn its costs and once to emit its wide nodes,
// except the first, built once.
WideTree collapse_wide_chunked(const ChunkedBuild& build, const CollapseOptions& options);

}  // namespace qbvh16::compiler
