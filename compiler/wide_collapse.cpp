// wide_collapse.cpp - the SAH-optimal collapse of a binary BVH into N-wide nodes, and the
// 8-bit child boxes of each wide node.
#include "wide_collapse.h"

#include <algorithm>
#include <array>
#include <atomic>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>
#include <thread>
#include <utility>

#include "qbvh16/detail/decode.h"

namespace qbvh16::compiler {
namespace {

constexpr double kNever = std::numeric_limits<double>::infinity();
constexpr int kFrameMinExponent = kMinWideExponent;  // 2^e stays a normal float: q * 2^e exact
constexpr int kFrameMaxExponent = kMaxWideExponent;
constexpr uint32_t kChildQMax = 255;
// Subtrees of at least this many binary nodes may be solved on another thread.
constexpr uint32_t kParallelNodes = 1u << 16;

// What the dynamic programme decided for one binary node. cost(n, i) is the least SAH cost of
// n's subtree when it may occupy up to i child slots of the wide node above it (i = 1: n itself
// is one child, a leaf or a wide node of its own).
struct Decision {
  bool as_leaf = false;  // for i = 1: a leaf rather than a wide node
  uint16_t fewer = 0;    // bit i: cost(n, i) is cost(n, i - 1), n does not use slot i
  // split[i], i >= 2 and not fewer: the left child gets split[i] of the i slots; split[1]: of
  // the wide node's own `width` slots, when n becomes one.
  uint8_t split[kMaxWideWidth + 1] = {};
};

struct Collapser {
  const Bvh& binary;
  const CollapseOptions& options;
  std::vector<Decision> decisions;
  // Primitives under each node, saturated at 255: only counts up to the leaf limit (at most
  // 32) are ever compared or stored, and a byte a node keeps the collapse's memory down.
  std::vector<uint8_t> primitives;
  double as_node_cost = 0;  // the root's, as a wide node (set by solve(0) for an inner root)
  std::atomic<int> spare_threads{0};

  // Index i = 1..width; [0] unused. A fixed array: a table per node, returned up the
  // recursion, allocated from the heap was a large share of the collapse's time.
  using Costs = std::array<double, kMaxWideWidth + 1>;

  // distribute(n, j): the least cost of n's two children sharing j >= 2 slots; k to the left.
  double distribute(const Costs& left, const Costs& right, uint32_t j, uint8_t* best_k) const {
    double best = kNever;
    for (uint32_t k = 1; k < j; ++k) {
      const double c = left[k] + right[j - k];
      if (c < best) {  // strict: the smallest k wins a tie, so the result is deterministic
        best = c;
        *best_k = uint8_t(k);
      }
    }
    return best;
  }

  // The cost table of node n's subtree of `size` nodes (post-order), filling decisions[n] and
  // below. Large subtrees' right halves go to spare threads: each node writes only its own
  // entries, so the tables do not depend on the threads. (The binary tree is stored depth
  // first, so a node's left subtree is the nodes from n + 1 up to its right child.)
  Costs solve(uint32_t n, uint32_t size) {
    const BuildNode& node = binary.nodes[n];
    const uint32_t width = options.width;
    const double area = node.box.half_area();
    Decision& d = decisions[n];
    Costs cost;
    cost.fill(kNever);
    if (node.leaf()) {
      if (node.count > options.max_leaf)
        throw std::invalid_argument("collapse_wide: a binary leaf holds " + std::to_string(node.count) +
                                    " primitives, more than the wide leaves' " +
                                    std::to_string(options.max_leaf));
      primitives[n] = uint8_t(node.count);
      d.as_leaf = true;
      for (uint32_t i = 1; i <= width; ++i) cost[i] = area * node.count * options.primitive_cost;
      d.fewer = uint16_t(~1u);  // a leaf fills one slot whatever it is offered
      return cost;
    }
    const uint32_t left_size = node.child[1] - node.child[0], right_size = size - 1 - left_size;
    Costs left, right;
    if (size >= kParallelNodes && spare_threads.fetch_sub(1) > 0) {
      std::thread worker([&] { right = solve(node.child[1], right_size); });
      left = solve(node.child[0], left_size);
      worker.join();
      spare_threads.fetch_add(1);
    } else {
      if (size >= kParallelNodes) spare_threads.fetch_add(1);
      left = solve(node.child[0], left_size);
      right = solve(node.child[1], right_size);
    }
    primitives[n] = uint8_t(std::min(255u, uint32_t(primitives[node.child[0]]) + primitives[node.child[1]]));
    // i = 1: a wide node whose children share all `width` slots, or (small enough) a leaf.
    uint8_t k = 1;
    const double as_node = area * options.node_cost + distribute(left, right, width, &k);
    d.split[1] = k;  // the split of the wide node's own slots, used when it becomes one
    if (n == 0) as_node_cost = as_node;
    const double as_leaf =
        primitives[n] <= options.max_leaf ? area * primitives[n] * options.primitive_cost : kNever;
    d.as_leaf = as_leaf <= as_node;  // a tie goes to the leaf: one fetch less
    cost[1] = d.as_leaf ? as_leaf : as_node;
    for (uint32_t i = 2; i <= width; ++i) {
      const double split = distribute(left, right, i, &d.split[i]);
      if (cost[i - 1] <= split) {
        cost[i] = cost[i - 1];
        d.fewer |= uint16_t(1u << i);
      } else {
        cost[i] = split;
      }
    }
    return cost;
  }
};

struct Emitter {
  const Bvh& binary;
  const std::vector<Decision>& decisions;
  const std::vector<uint8_t>& primitives;

  // Where node m's primitives begin in the order: at its leftmost leaf's (the build lists a
  // subtree's primitives together, leaf by leaf from the left).
  uint32_t first_primitive(uint32_t m) const {
    while (!binary.nodes[m].leaf()) m = binary.nodes[m].child[0];
    return binary.nodes[m].first;
  }
  WideTree& tree;

  // The children that binary node n contributes when it may take `slots` slots.
  void gather(uint32_t n, uint32_t slots, std::vector<uint32_t>& out) const {
    const Decision& d = decisions[n];
    while (slots > 1 && (d.fewer >> slots & 1u)) --slots;
    if (slots == 1) {
      out.push_back(n);
      return;
    }
    const BuildNode& node = binary.nodes[n];
    gather(node.child[0], d.split[slots], out);
    gather(node.child[1], slots - d.split[slots], out);
  }

  // Makes binary node n (an inner node chosen as a wide node) wide node `index`, and its wide
  // descendants after it, depth first. Returns the depth below and including it.
  uint32_t emit(uint32_t n, uint32_t index, uint32_t width) {
    std::vector<uint32_t> members;
    const BuildNode& node = binary.nodes[n];
    if (node.leaf()) {
      members.push_back(n);  // a root that is one leaf: one wide node with one child
    } else {
      const Decision& d = decisions[n];
      gather(node.child[0], d.split[1], members);
      gather(node.child[1], width - d.split[1], members);
    }
    WideBuildNode& w = tree.nodes[index];
    w.child_count = uint32_t(members.size());
    for (uint32_t c = 0; c < w.child_count; ++c) {
      const uint32_t m = members[c];
      WideChild& child = w.child[c];
      child.box = binary.nodes[m].box;
      w.box.grow(child.box);
      child.leaf = decisions[m].as_leaf;
      if (child.leaf) {
        child.index = first_primitive(m);
        child.count = primitives[m];
        ++tree.leaf_count;
      }
    }
    w.frame = wide_frame(w.box);
    for (uint32_t c = 0; c < w.child_count; ++c) w.q[c] = quantize_child_box(w.frame, w.child[c].box);
    // The inner children get consecutive indices (the file addresses them from one base),
    // all after this node; then each is filled, depth first.
    std::vector<std::pair<uint32_t, uint32_t>> inner;  // (binary node, wide index)
    for (uint32_t c = 0; c < w.child_count; ++c) {
      if (w.child[c].leaf) continue;
      w.child[c].index = uint32_t(tree.nodes.size()) + uint32_t(inner.size());
      inner.emplace_back(members[c], w.child[c].index);
    }
    tree.nodes.resize(tree.nodes.size() + inner.size());  // invalidates w
    uint32_t depth = 1;
    for (const auto& [m, child_index] : inner) depth = std::max(depth, 1 + emit(m, child_index, width));
    return depth;
  }
};

// decode_box_coordinate, as every reader decodes a child's coordinate.
float decode(float origin, float scale, uint32_t q) {
  return decode_box_coordinate<float>(origin, scale, static_cast<float>(q));
}

}  // namespace

float WideFrame::scale(int a) const { return wide_scale(exponent[a]); }

WideFrame wide_frame(const Aabb& box) {
  WideFrame f;
  for (int a = 0; a < 3; ++a) {
    f.origin[a] = box.lo[a];
    const double extent = double(box.hi[a]) - double(box.lo[a]);
    int e = kFrameMinExponent;
    if (extent > 0) {
      int exp2 = 0;
      std::frexp(extent / kChildQMax, &exp2);  // extent / 255 < 2^exp2
      e = std::max(kFrameMinExponent, std::min(kFrameMaxExponent, exp2));
    }
    // The float decode rounds: take the smallest e whose last step still reaches hi.
    while (e < kFrameMaxExponent && decode(f.origin[a], std::ldexp(1.0f, e), kChildQMax) < box.hi[a]) ++e;
    while (e > kFrameMinExponent && decode(f.origin[a], std::ldexp(1.0f, e - 1), kChildQMax) >= box.hi[a]) --e;
    f.exponent[a] = int8_t(e);
  }
  return f;
}

QuantizedChildBox quantize_child_box(const WideFrame& f, const Aabb& child) {
  QuantizedChildBox q{};
  for (int a = 0; a < 3; ++a) {
    const float s = f.scale(a);
    // Estimates from the exact quotient, then moved to the decode's own answer: the largest
    // q whose decode is at most lo, the smallest whose decode is at least hi.
    const double lo_estimate = std::floor((double(child.lo[a]) - f.origin[a]) / s);
    const double hi_estimate = std::ceil((double(child.hi[a]) - f.origin[a]) / s);
    uint32_t lo = uint32_t(std::max(0.0, std::min(double(kChildQMax), lo_estimate)));
    uint32_t hi = uint32_t(std::max(0.0, std::min(double(kChildQMax), hi_estimate)));
    while (lo > 0 && decode(f.origin[a], s, lo) > child.lo[a]) --lo;
    while (lo < kChildQMax && decode(f.origin[a], s, lo + 1) <= child.lo[a]) ++lo;
    while (hi < kChildQMax && decode(f.origin[a], s, hi) < child.hi[a]) ++hi;
    while (hi > 0 && decode(f.origin[a], s, hi - 1) >= child.hi[a]) --hi;
    if (lo > hi) lo = hi;  // both decode to the same value, which then equals lo and hi
    q.lo[a] = uint8_t(lo);
    q.hi[a] = uint8_t(hi);
  }
  return q;
}

Aabb decode_child_box(const WideFrame& f, const QuantizedChildBox& q) {
  Aabb b;
  for (int a = 0; a < 3; ++a) {
    b.lo[a] = decode(f.origin[a], f.scale(a), q.lo[a]);
    b.hi[a] = decode(f.origin[a], f.scale(a), q.hi[a]);
  }
  return b;
}

WideTree collapse_wide(const Bvh& binary, const CollapseOptions& options) {
  if (options.width < 2 || options.width > kMaxWideWidth)
    throw std::invalid_argument("collapse_wide: width must be 2.." + std::to_string(kMaxWideWidth));
  if (options.max_leaf < 1 || options.max_leaf > kMaxLeafPrimitives)
    throw std::invalid_argument("collapse_wide: max_leaf must be 1.." + std::to_string(kMaxLeafPrimitives));
  WideTree tree;
  tree.order = binary.order;
  if (binary.nodes.empty()) return tree;
  Collapser c{binary, options, std::vector<Decision>(binary.nodes.size()), std::vector<uint8_t>(binary.nodes.size())};
  c.spare_threads = int(std::max(1u, options.threads)) - 1;
  const Collapser::Costs root = c.solve(0, uint32_t(binary.nodes.size()));
  const BuildNode& r = binary.nodes[0];
  const double root_area = r.box.half_area();
  // The root is always a wide node (a lone leaf gets one as its parent).
  const double cost = r.leaf() ? root_area * options.node_cost + root[1] : c.as_node_cost;
  tree.sah_cost = root_area > 0 ? cost / root_area : cost;
  tree.nodes.emplace_back();
  Emitter e{binary, c.decisions, c.primitives, tree};
  tree.depth = e.emit(0, 0, options.width);
  return tree;
}

}  // namespace qbvh16::compiler
