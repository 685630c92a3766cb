// sah_builder.cpp - binned SAH build, parallel over subtrees, deterministic.
#include "sah_builder.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <functional>
#include <stdexcept>
#include <thread>

#include "qbvh16/detail/format.h"

namespace qbvh16::compiler {
namespace {

// Below this many primitives a subtree is built by the thread that reached it.
constexpr uint32_t kParallelGrain = 1u << 16;
// From this node depth on (root = 1), splits are object medians: each level then halves the
// primitives, and a subtree of at most kMaxPrimitives < 2^31 of them needs at most 31 more
// levels, so leaves end at node depth 64 or above, pair level 63 or above: within the format's
// kMaxTreeDepth whatever the distribution of the input.
constexpr uint32_t kMedianSplitDepth = kMaxTreeDepth - 32;

struct Builder {
  const std::vector<Aabb>& boxes;
  const BuildOptions& options;
  std::vector<uint32_t>& order;
  std::vector<float> centroid[3];
  std::atomic<int> spare_threads;

  Builder(const std::vector<Aabb>& b, const BuildOptions& o, std::vector<uint32_t>& ord)
      : boxes(b), options(o), order(ord), spare_threads(int(std::max(1u, o.threads)) - 1) {
    for (int a = 0; a < 3; ++a) {
      centroid[a].resize(boxes.size());
      for (size_t i = 0; i < boxes.size(); ++i) centroid[a][i] = boxes[i].centroid(a);
    }
  }

  Aabb range_box(uint32_t begin, uint32_t end) const {
    Aabb box;
    for (uint32_t i = begin; i < end; ++i) box.grow(boxes[order[i]]);
    return box;
  }

  // Returns the split position in [begin, end), both sides non-empty.
  uint32_t split(uint32_t begin, uint32_t end, uint32_t depth) {
    float clo[3], chi[3];
    for (int a = 0; a < 3; ++a) {
      clo[a] = std::numeric_limits<float>::infinity();
      chi[a] = -std::numeric_limits<float>::infinity();
    }
    for (uint32_t i = begin; i < end; ++i)
      for (int a = 0; a < 3; ++a) {
        clo[a] = std::min(clo[a], centroid[a][order[i]]);
        chi[a] = std::max(chi[a], centroid[a][order[i]]);
      }
    int widest = 0;
    for (int a = 1; a < 3; ++a)
      if (chi[a] - clo[a] > chi[widest] - clo[widest]) widest = a;
    if (!(chi[widest] > clo[widest])) return begin + (end - begin) / 2;  // all centroids equal

    if (depth >= kMedianSplitDepth) {
      const uint32_t mid = begin + (end - begin) / 2;
      const std::vector<float>& c = centroid[widest];
      std::nth_element(order.begin() + begin, order.begin() + mid, order.begin() + end,
                       [&](uint32_t x, uint32_t y) { return c[x] < c[y] || (c[x] == c[y] && x < y); });
      return mid;
    }

    if (options.bins == 0) return sweep_split(begin, end);

    const uint32_t bins = options.bins;
    struct Bin {
      Aabb box;
      uint32_t count = 0;
    };
    double best_cost = std::numeric_limits<double>::infinity();
    int best_axis = -1;
    uint32_t best_bin = 0;
    std::vector<Bin> bin(bins);
    std::vector<double> right_cost(bins);
    for (int a = 0; a < 3; ++a) {
      const float extent = chi[a] - clo[a];
      if (!(extent > 0.0f)) continue;
      std::fill(bin.begin(), bin.end(), Bin{});
      const double k = double(bins) / double(extent);
      for (uint32_t i = begin; i < end; ++i) {
        const uint32_t p = order[i];
        const uint32_t b = std::min(bins - 1, uint32_t((double(centroid[a][p]) - clo[a]) * k));
        bin[b].box.grow(boxes[p]);
        ++bin[b].count;
      }
      // Sweep from the right, then from the left: cost of a plane after bin b.
      Aabb right;
      uint32_t right_count = 0;
      for (uint32_t b = bins - 1; b > 0; --b) {
        right.grow(bin[b].box);
        right_count += bin[b].count;
        right_cost[b - 1] = right.half_area() * right_count;
      }
      Aabb left;
      uint32_t left_count = 0;
      for (uint32_t b = 0; b + 1 < bins; ++b) {
        left.grow(bin[b].box);
        left_count += bin[b].count;
        if (left_count == 0 || left_count == end - begin) continue;
        const double cost = left.half_area() * left_count + right_cost[b];
        if (cost < best_cost) {
          best_cost = cost;
          best_axis = a;
          best_bin = b;
        }
      }
    }
    if (best_axis < 0) return begin + (end - begin) / 2;
    const double k = double(bins) / double(chi[best_axis] - clo[best_axis]);
    const std::vector<float>& c = centroid[best_axis];
    const float lo = clo[best_axis];
    auto mid = std::stable_partition(order.begin() + begin, order.begin() + end, [&](uint32_t p) {
      return std::min(bins - 1, uint32_t((double(c[p]) - lo) * k)) <= best_bin;
    });
    return uint32_t(mid - order.begin());
  }

  // Full sweep SAH: every object partition along every axis, in centroid order. Exact where
  // binning approximates; O(n log n) per node. Kept to measure what binning costs (README).
  uint32_t sweep_split(uint32_t begin, uint32_t end) {
    const uint32_t n = end - begin;
    std::vector<uint32_t> sorted[3];
    std::vector<double> right_cost(n);
    double best_cost = std::numeric_limits<double>::infinity();
    int best_axis = 0;
    uint32_t best_left = n / 2;
    for (int a = 0; a < 3; ++a) {
      const std::vector<float>& c = centroid[a];
      sorted[a].assign(order.begin() + begin, order.begin() + end);
      std::sort(sorted[a].begin(), sorted[a].end(),
                [&](uint32_t x, uint32_t y) { return c[x] < c[y] || (c[x] == c[y] && x < y); });
      Aabb right;
      for (uint32_t i = n; i-- > 1;) {
        right.grow(boxes[sorted[a][i]]);
        right_cost[i] = right.half_area() * (n - i);
      }
      Aabb left;
      for (uint32_t i = 1; i < n; ++i) {
        left.grow(boxes[sorted[a][i - 1]]);
        const double cost = left.half_area() * i + right_cost[i];
        if (cost < best_cost) {
          best_cost = cost;
          best_axis = a;
          best_left = i;
        }
      }
    }
    std::copy(sorted[best_axis].begin(), sorted[best_axis].end(), order.begin() + begin);
    return begin + best_left;
  }

  // Appends the subtree over order[begin, end) to `nodes` depth-first; returns its depth.
  uint32_t build(std::vector<BuildNode>& nodes, uint32_t begin, uint32_t end, uint32_t depth) {
    const uint32_t self = uint32_t(nodes.size());
    nodes.emplace_back();
    nodes[self].box = range_box(begin, end);
    if (end - begin <= options.max_leaf) {
      nodes[self].first = begin;
      nodes[self].count = end - begin;
      if (options.progress) options.progress->advance(end - begin);
      return 1;
    }
    const uint32_t mid = split(begin, end, depth);

    const bool parallel = end - begin >= kParallelGrain && spare_threads.fetch_sub(1) > 0;
    if (!parallel) {
      if (end - begin >= kParallelGrain) spare_threads.fetch_add(1);
      nodes[self].child[0] = uint32_t(nodes.size());
      const uint32_t d0 = build(nodes, begin, mid, depth + 1);
      nodes[self].child[1] = uint32_t(nodes.size());
      const uint32_t d1 = build(nodes, mid, end, depth + 1);
      return 1 + std::max(d0, d1);
    }
    // The right subtree goes to another thread, into its own vector, and is appended after
    // the left one: the same layout the sequential path produces.
    std::vector<BuildNode> right_nodes;
    uint32_t d1 = 0;
    std::thread worker([&] { d1 = build(right_nodes, mid, end, depth + 1); });
    nodes[self].child[0] = uint32_t(nodes.size());
    const uint32_t d0 = build(nodes, begin, mid, depth + 1);
    worker.join();
    spare_threads.fetch_add(1);
    const uint32_t offset = uint32_t(nodes.size());
    nodes[self].child[1] = offset;
    for (BuildNode n : right_nodes) {
      if (!n.leaf()) {
        n.child[0] += offset;
        n.child[1] += offset;
      }
      nodes.push_back(n);
    }
    return 1 + std::max(d0, d1);
  }
};

}  // namespace

Bvh build_sah(const std::vector<Aabb>& primitive_boxes, const BuildOptions& options) {
  if (primitive_boxes.empty()) throw std::invalid_argument("build_sah: no primitives");
  if (options.max_leaf < 1 || options.max_leaf > kMaxLeafPrimitives)
    throw std::invalid_argument("build_sah: leaf size out of range");
  Bvh bvh;
  bvh.order.resize(primitive_boxes.size());
  for (uint32_t i = 0; i < bvh.order.size(); ++i) bvh.order[i] = i;
  Builder builder(primitive_boxes, options, bvh.order);
  bvh.nodes.reserve(2 * primitive_boxes.size() / std::max(1u, options.max_leaf / 2) + 1);
  bvh.depth = builder.build(bvh.nodes, 0, uint32_t(primitive_boxes.size()), 1);
  return bvh;
}

}  // namespace qbvh16::compiler
