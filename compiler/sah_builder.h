// sah_builder.h - binary BVH over primitive boxes by the surface area heuristic.
//
// Binned SAH (Wald 2007) over all three axes, or a full sweep (bins = 0) for comparison. A node becomes a leaf once it holds at most
// `max_leaf` primitives: fat leaves are what make the per-leaf quantization pay, so leaves are
// filled as far as the limit allows rather than cut where the SAH alone would stop.
#pragma once

#include <cstdint>
#include <memory>
#include <vector>

#include "aabb.h"
#include "progress.h"

namespace qbvh16::compiler {

struct BuildOptions {
  uint32_t max_leaf = 16;
  unsigned threads = 1;
  uint32_t bins = 32;            // 0: full sweep SAH instead of binning
  Progress* progress = nullptr;  // advanced by the primitives of each leaf made
};

// Nodes are stored depth-first, children of node i after it; node 0 is the root.
struct BuildNode {
  Aabb box;                    // box of the primitives' build boxes (the writer recomputes boxes after decode)
  uint32_t child[2] = {0, 0};  // inner node: node indices
  uint32_t first = 0;          // leaf: range in Bvh::order
  uint32_t count = 0;          // 0 for an inner node
  bool leaf() const { return count != 0; }
};

struct Bvh {
  std::vector<BuildNode> nodes;
  std::vector<uint32_t> order;  // primitive indices, leaf by leaf
  uint32_t depth = 0;           // levels, root = 1
};

// The layout of a binary tree as sibling pairs (spec/qbvh16.md 6.3, 13 rule 3): number_pairs
// gives each inner node n its pair pair_of[n], in depth-first order, so that every pair comes
// after the pair that references it, and returns the pair count (1 for a tree that is one leaf,
// whose pair holds the leaf and an empty slot: a reader always starts at pair 0); fill_pairs
// then calls set_child(pair, slot, node) for every slot, node -1 for the empty one.
inline uint32_t number_pairs(const Bvh& bvh, std::vector<uint32_t>& pair_of) {
  pair_of.assign(bvh.nodes.size(), 0);
  uint32_t count = 0;
  for (uint32_t n = 0; n < bvh.nodes.size(); ++n)
    if (!bvh.nodes[n].leaf()) pair_of[n] = count++;
  return bvh.nodes[0].leaf() ? 1 : count;
}
template <class SetChild>
void fill_pairs(const Bvh& bvh, const std::vector<uint32_t>& pair_of, const SetChild& set_child) {
  if (bvh.nodes[0].leaf()) {
    set_child(0u, 0, int64_t(0));
    set_child(0u, 1, int64_t(-1));
    return;
  }
  for (uint32_t n = 0; n < bvh.nodes.size(); ++n) {
    if (bvh.nodes[n].leaf()) continue;
    set_child(pair_of[n], 0, int64_t(bvh.nodes[n].child[0]));
    set_child(pair_of[n], 1, int64_t(bvh.nodes[n].child[1]));
  }
}

// Deterministic: the same boxes give the same tree for every thread count.
// Takes the boxes by value: a caller that moves them in lets the build free them early.
Bvh build_sah(std::vector<Aabb> primitive_boxes, const BuildOptions& options);

// The same tree built in pieces, for scenes whose whole binary tree would not fit in memory
// (compile.h, CompileOptions::memory_limit). The constructor splits the top of the tree as
// build_sah splits it, down to nodes of at most `chunk_primitives` primitives: the chunks,
// which are the leaves of top() (first, count: the chunk's range of the whole tree's order).
// chunk(c) then builds chunk c's subtree, exactly the one build_sah makes below that node
// (leaves counting `first` from the chunk's start, `order` holding the scene's primitive
// indices), the same on every call, so that a caller can build each chunk, keep what it
// needs, free it, and build it again later. Deterministic for every thread count.
class ChunkedBuild {
 public:
  ChunkedBuild(std::vector<Aabb> primitive_boxes, const BuildOptions& options, uint32_t chunk_primitives);
  ~ChunkedBuild();
  ChunkedBuild(const ChunkedBuild&) = delete;
  ChunkedBuild& operator=(const ChunkedBuild&) = delete;

  const Bvh& top() const { return top_; }  // its order and depth are left empty
  uint32_t chunk_count() const;
  uint32_t chunk_of_leaf(uint32_t top_node) const { return chunk_of_leaf_[top_node]; }
  uint32_t chunk_begin(uint32_t c) const;  // where chunk c's primitives begin in the order
  uint32_t chunk_size(uint32_t c) const;   // its primitives
  uint32_t chunk_depth(uint32_t c) const;  // its root's depth in the whole tree (root = 1)
  Bvh chunk(uint32_t c) const;

 private:
  struct State;
  std::unique_ptr<State> state_;
  Bvh top_;
  std::vector<uint32_t> chunk_of_leaf_;
};

}  // namespace qbvh16::compiler
