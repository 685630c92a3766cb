// pair_traversal.h - the traversal of the paper's binary tree of sibling pairs (spec/qbvh16.md
// 8.6), closest and any hit, for the CPU and CUDA runtimes.
#pragma once

#include <cstdint>

#include "qbvh16/detail/layouts.h"

namespace qbvh16 {

// The traversal of one ray, as a state that advances one step at a time: visit a pair (test
// its two boxes), or test one primitive of a leaf the pair's box test opened. trace_with runs
// it to the end; the CUDA runtime's persistent kernel interleaves it with fetching new rays, so
// that a thread whose ray has ended takes another instead of idling until its warp is done. The
// steps are the same, in the same order, either way, hence the same hits (any-hit queries
// included).
//
// Per pair, the children are visited nearest first; inner children go on the stack. The leaves
// among a pair's children are intersected before descending, nearer first, one primitive per
// step: on a GPU the threads of a warp that hit a leaf in either slot then test their
// primitives together.
template <class Layout>
struct Traversal {
  HitRecorder rec;
  RayPrecomp r;
  bool done;                       // rec.best is the answer
  uint32_t pair;                   // the pair to visit when no leaf work is pending
  typename Layout::LeafState leaf; // the open leaf; primitives [prim, leaf.end) are to test
  uint32_t prim;
  uint32_t later;                  // the pair's other leaf hit, or kInvalidId
  float later_t;
  NodeInfo inner[2];               // the pair's inner children hit, or kEmptyNode
  float inner_t[2];
  int stack_size;

  QBVH16_HD void start(const Ray& ray, bool any_hit) {
    rec = HitRecorder::start(ray, any_hit);
    done = !prepare_ray(ray, &r);
    pair = 0;
    leaf.begin = leaf.end = prim = 0;
    later = kInvalidId;
    stack_size = 0;
  }

  QBVH16_HD bool has_leaf_work() const { return prim < leaf.end; }

  // Tests the children of `pair`: opens the nearer leaf hit, keeps the inner children hit for
  // descend(), which comes at once if no leaf was hit.
  QBVH16_HD void visit_pair(const SceneView& s, StackEntry* stack) {
    float lo[2][3], hi[2][3];
    NodeInfo info[2];
    Layout::load_pair(s, pair, lo, hi, info);
    // The small arrays are indexed only by the unrolled c, so a GPU keeps them in registers.
    bool hit[2] = {false, false};
    float t_entry[2] = {0.0f, 0.0f};
#if !defined(__CUDACC__)
    // The CPU: both boxes in one SSE2 slab test, each lane computing what intersect_box does.
    Lanes4 lo4[3], hi4[3];
    for (int a = 0; a < 3; ++a) {
      lo4[a] = Lanes4::pair(lo[0][a], lo[1][a]);
      hi4[a] = Lanes4::pair(hi[0][a], hi[1][a]);
    }
    Lanes4 entry4;
    const int bits = intersect_boxes<Lanes4>(r, lo4, hi4, rec.cull, &entry4).bits();
    float t4[4];
    entry4.store(t4);
    QBVH16_UNROLL
    for (int c = 0; c < 2; ++c) {
      hit[c] = info[c] != kEmptyNode && ((bits >> c) & 1);
      t_entry[c] = t4[c];
    }
#else
    QBVH16_UNROLL
    for (int c = 0; c < 2; ++c)
      hit[c] = info[c] != kEmptyNode && intersect_box(r, lo[c], hi[c], rec.cull, &t_entry[c]);
#endif
    const bool leaf_hit[2] = {hit[0] && (info[0] & kLeafBit) != 0, hit[1] && (info[1] & kLeafBit) != 0};
    inner[0] = hit[0] && !leaf_hit[0] ? info[0] : kEmptyNode;
    inner[1] = hit[1] && !leaf_hit[1] ? info[1] : kEmptyNode;
    inner_t[0] = t_entry[0];
    inner_t[1] = t_entry[1];
    if (!leaf_hit[0] && !leaf_hit[1]) {
      descend(stack);
      return;
    }
    // The nearer leaf first (on a tie, slot 0); an any-hit query keeps slot order, the
    // reference order (spec 8.5). (Selections, not indexing by a run-time slot, keep the
    // arrays in a GPU's registers.)
    const bool both = leaf_hit[0] && leaf_hit[1];
    const bool second_first = leaf_hit[1] && (!leaf_hit[0] || (!rec.any_hit && t_entry[1] < t_entry[0]));
    leaf = Layout::open_leaf(s, (second_first ? info[1] : info[0]) & kNodeIndexMask);
    prim = leaf.begin;
    later = both ? ((second_first ? info[0] : info[1]) & kNodeIndexMask) : kInvalidId;
    later_t = second_first ? t_entry[0] : t_entry[1];
  }

  // Tests one primitive of the open leaf (the CPU: all that are left); after its last, the
  // pair's other leaf, if the cull distance has not moved in front of it meanwhile, or the
  // descent.
  QBVH16_HD void step_primitive(const SceneView& s, StackEntry* stack) {
#if !defined(__CUDACC__)
    // The CPU has no warp to keep in step: the rest of the leaf at once (four quads at a time).
    const bool stop = Layout::intersect_primitives(s, leaf, prim, leaf.end, r, rec);
    prim = leaf.end - 1;
#else
    const bool stop = Layout::intersect_primitive(s, leaf, prim, r, rec);
#endif
    if (stop) {  // any-hit: the answer
      prim = leaf.end;
      done = true;
      return;
    }
    if (++prim < leaf.end) return;
    if (later != kInvalidId && later_t <= rec.cull) {
      leaf = Layout::open_leaf(s, later);
      prim = leaf.begin;
      later = kInvalidId;
      return;
    }
    later = kInvalidId;
    descend(stack);
  }

  // The next pair: the nearer inner child still in front of the cull distance (a leaf just hit
  // may have moved it), the other one onto the stack; else the nearest pending subtree.
  QBVH16_HD void descend(StackEntry* stack) {
    const bool take[2] = {inner[0] != kEmptyNode && inner_t[0] <= rec.cull,
                          inner[1] != kEmptyNode && inner_t[1] <= rec.cull};
    if (take[0] && take[1]) {  // nearer first; on a tie, slot 0
      const bool second_nearer = inner_t[1] < inner_t[0];
      stack[stack_size++] = second_nearer ? StackEntry{inner[0], inner_t[0]} : StackEntry{inner[1], inner_t[1]};
      pair = second_nearer ? inner[1] : inner[0];
      return;
    }
    if (take[0] || take[1]) {
      pair = take[0] ? inner[0] : inner[1];
      return;
    }
    done = !pop_reachable(stack, stack_size, rec.cull, &pair);
  }

  // One round: pairs until leaf work or the end, then that leaf work. On a GPU the threads of a
  // warp that reach a leaf wait for the others, and then all test their leaves together; the
  // CUDA runtime's persistent kernel runs rounds between taking new rays.
  QBVH16_HD void advance(const SceneView& s, StackEntry* stack) {
    while (!done && !has_leaf_work()) visit_pair(s, stack);
    while (has_leaf_work()) step_primitive(s, stack);
  }

  QBVH16_HD void run(const SceneView& s, StackEntry* stack) {
    while (!done) advance(s, stack);
  }
  static constexpr int kStackSize = int(kMaxTreeDepth);  // a pair pushes at most one entry
  static constexpr bool kVotes = false;  // advance takes no vote: the CUDA kernel calls it alone
};

}  // namespace qbvh16
