// sah_builder.cpp - binned SAH build, parallel over subtrees, deterministic.
#include "sah_builder.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <memory>
#include <stdexcept>
#include <thread>

#include "box4.h"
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
// Up to this many primitives a node's split search sorts them by bin rather than binning.
constexpr uint32_t kFewPrimitives = 64;

// A primitive as the builder moves it: its box and its index, partitioned in place node by
// node, so that every pass over a node's primitives reads memory in order (gathering the boxes
// by index made each pass a cache miss per primitive).
// Laid out so that each corner loads as four lanes (box4.h; the fourth is ignored).
struct BuildPrimitive {
  float lo[3];
  uint32_t index;
  float hi[3];
  float unused;

  BuildPrimitive() = default;
  BuildPrimitive(const Aabb& b, uint32_t i)
      : lo{b.lo[0], b.lo[1], b.lo[2]}, index(i), hi{b.hi[0], b.hi[1], b.hi[2]}, unused(0) {}
  Box4 box() const { return Box4{Lanes3::load(lo), Lanes3::load(hi)}; }
  Lanes3 centroids() const { return midpoint(Lanes3::load(lo), Lanes3::load(hi)); }
  float centroid(int a) const { return 0.5f * lo[a] + 0.5f * hi[a]; }  // Aabb::centroid
};
static_assert(sizeof(BuildPrimitive) == 32, "two loads of four lanes");

// What a node's pass over its primitives gathers: their boxes' union and their centroids'.
struct RangeBounds {
  Box4 box, centroids;
  void grow(const BuildPrimitive& p) {
    box.grow(p.box());
    centroids.grow(p.centroids());
  }
  void grow(const RangeBounds& r) {
    box.grow(r.box);
    centroids.grow(r.centroids);
  }
};

// Where a node is split, and what each side's pass over its primitives would gather.
struct Split {
  uint32_t mid;  // in (begin, end): both sides non-empty
  RangeBounds left, right;
};

// The bins of one split search, kept per thread and reused (a node allocating its own was a
// large share of the build's time). Every bin is empty between searches: a search grows the
// bins its primitives fall in, notes them in `used`, and empties just those when it is done,
// so that a node of a few primitives neither clears nor scans the bins it does not touch.
struct BinScratch {
  struct Bin {
    RangeBounds bounds;  // of the primitives in the bin: their boxes and their centroids
    uint32_t count = 0;
  };
  uint32_t bins = 0;
  std::vector<Bin> bin[3];         // per axis, `bins` of them
  std::vector<uint64_t> used[3];   // per axis, a bit per bin that holds a primitive
  std::vector<uint32_t> occupied;  // one axis's used bins, in order
  std::vector<double> right_cost;
  std::vector<uint32_t> sorted[3];  // the sweep's

  void size_for(uint32_t n) {
    if (bins == n) return;
    bins = n;
    for (int a = 0; a < 3; ++a) {
      bin[a].assign(n, Bin{});
      used[a].assign((n + 63) / 64, 0);
    }
  }
  // Lists axis a's used bins, in order, into `occupied`.
  void list_used(int a) {
    occupied.clear();
    for (size_t w = 0; w < used[a].size(); ++w)
      for (uint64_t bits = used[a][w]; bits != 0; bits &= bits - 1)
        occupied.push_back(uint32_t(w * 64 + uint32_t(__builtin_ctzll(bits))));
  }
  // Empties axis a's used bins, for the next search.
  void empty_bins(int a) {
    for (size_t w = 0; w < used[a].size(); ++w) {
      for (uint64_t bits = used[a][w]; bits != 0; bits &= bits - 1)
        bin[a][w * 64 + uint32_t(__builtin_ctzll(bits))] = Bin{};
      used[a][w] = 0;
    }
  }
};

// Where a subtree's nodes go: appended to a vector, or (in_place) written into a vector sized
// for the whole tree beforehand, from index `next` on, which lets two threads fill one array.
struct NodeWriter {
  std::vector<BuildNode>* nodes;
  bool in_place;
  uint32_t next;  // in_place: where the next node goes

  uint32_t add() {
    if (in_place) return next++;
    nodes->emplace_back();
    return uint32_t(nodes->size() - 1);
  }
  uint32_t size() const { return in_place ? next : uint32_t(nodes->size()); }
  BuildNode& operator[](uint32_t i) { return (*nodes)[i]; }
};

// A chunk of the chunked build: a node of the top whose subtree is built on its own.
struct TopChunk {
  uint32_t begin, end;  // its primitives' range in the builder's array
  uint32_t depth;       // its node's depth (root = 1): the median-split rule counts from it
  RangeBounds range;
};

struct Builder {
  const BuildOptions& options;
  std::vector<BuildPrimitive> prims;
  std::atomic<int> spare_threads;

  Builder(const std::vector<Aabb>& boxes, const BuildOptions& o)
      : options(o), prims(boxes.size()), spare_threads(int(std::max(1u, o.threads)) - 1) {
    for (uint32_t i = 0; i < boxes.size(); ++i) prims[i] = BuildPrimitive(boxes[i], i);
  }
  // Over a copy of some records, in their order (a chunk's, ChunkedBuild::chunk).
  Builder(std::vector<BuildPrimitive> records, const BuildOptions& o)
      : options(o), prims(std::move(records)), spare_threads(int(std::max(1u, o.threads)) - 1) {}

  RangeBounds bounds(uint32_t begin, uint32_t end) const {
    RangeBounds r;
    for (uint32_t i = begin; i < end; ++i) r.grow(prims[i]);
    return r;
  }

  // Moves the primitives for which `left` holds to the front of [begin, end); returns where
  // the others begin. In place and deterministic (the order within each side is not kept:
  // no split below depends on it, and leaves are put in index order).
  template <class Left>
  uint32_t partition(uint32_t begin, uint32_t end, const Left& left) {
    auto mid = std::partition(prims.begin() + begin, prims.begin() + end, left);
    return uint32_t(mid - prims.begin());
  }

  // A split where no plane separates the primitives: the lower half of their indices, then the
  // upper (by index, since the order partitions leave is not meaningful).
  uint32_t halves_by_index(uint32_t begin, uint32_t end) {
    sort_by_index(begin, end);
    return begin + (end - begin) / 2;
  }
  void sort_by_index(uint32_t begin, uint32_t end) {
    std::sort(prims.begin() + begin, prims.begin() + end,
              [](const BuildPrimitive& x, const BuildPrimitive& y) { return x.index < y.index; });
  }

  // A split with each side's bounds gathered by a pass over it.
  Split split_at(uint32_t begin, uint32_t mid, uint32_t end) const {
    return Split{mid, bounds(begin, mid), bounds(mid, end)};
  }

  Split split(uint32_t begin, uint32_t end, uint32_t depth, const RangeBounds& range, BinScratch& scratch) {
    const Aabb centroid_bounds = range.centroids.aabb();
    const float* clo = centroid_bounds.lo;
    const float* chi = centroid_bounds.hi;
    int widest = 0;
    for (int a = 1; a < 3; ++a)
      if (chi[a] - clo[a] > chi[widest] - clo[widest]) widest = a;
    if (!(chi[widest] > clo[widest])) return split_at(begin, halves_by_index(begin, end), end);  // all centroids equal

    if (depth >= kMedianSplitDepth) {
      const uint32_t mid = begin + (end - begin) / 2;
      std::nth_element(prims.begin() + begin, prims.begin() + mid, prims.begin() + end,
                       [&](const BuildPrimitive& x, const BuildPrimitive& y) {
                         const float cx = x.centroid(widest), cy = y.centroid(widest);
                         return cx < cy || (cx == cy && x.index < y.index);
                       });
      return split_at(begin, mid, end);
    }

    if (options.bins == 0) return split_at(begin, sweep_split(begin, end, scratch), end);

    const uint32_t bins = options.bins;
    scratch.size_for(bins);
    double k[3];
    bool spread[3];
    for (int a = 0; a < 3; ++a) {
      const float extent = chi[a] - clo[a];
      spread[a] = extent > 0.0f;
      k[a] = spread[a] ? double(bins) / double(extent) : 0.0;
    }
    auto bin_of = [&](float centroid, int a) {
      return std::min(bins - 1, uint32_t((double(centroid) - clo[a]) * k[a]));
    };
    // One pass bins the primitives on all three axes; each bin gathers its primitives' boxes,
    // for the costs, and their centroids, so that the chosen plane's sides have their bounds
    // without another pass.
    for (uint32_t i = begin; i < end; ++i) {
      const BuildPrimitive& p = prims[i];
      const Box4 box = p.box();
      const Lanes3 centroid = p.centroids();
      float c[4];
      centroid.store(c);  // the lanes are Aabb::centroid to the bit (box4.h)
      for (int a = 0; a < 3; ++a) {
        if (!spread[a]) continue;
        const uint32_t b = bin_of(c[a], a);
        BinScratch::Bin& bin = scratch.bin[a][b];
        bin.bounds.box.grow(box);
        bin.bounds.centroids.grow(centroid);
        ++bin.count;
        scratch.used[a][b >> 6] |= uint64_t(1) << (b & 63);
      }
    }
    // The planes between bins, per axis: the cost of a plane after bin b is that of the
    // occupied bins up to b on the left and after b on the right. Between two occupied bins
    // the planes all cost the same, and the first of them is the one kept (the comparison is
    // strict), so only planes right after an occupied bin need trying: the occupied bins, in
    // order, are all the sweeps read.
    double best_cost = std::numeric_limits<double>::infinity();
    int best_axis = -1;
    uint32_t best_bin = 0;
    Split best{};
    for (int a = 0; a < 3; ++a) {
      if (!spread[a]) continue;
      scratch.list_used(a);
      const std::vector<uint32_t>& occupied = scratch.occupied;
      const std::vector<BinScratch::Bin>& bin = scratch.bin[a];
      const size_t m = occupied.size();
      if (m >= 2) {
        // Sweep from the right, then from the left.
        scratch.right_cost.resize(m);
        Box4 right;
        uint32_t right_count = 0;
        for (size_t i = m - 1; i > 0; --i) {
          right.grow(bin[occupied[i]].bounds.box);
          right_count += bin[occupied[i]].count;
          scratch.right_cost[i - 1] = right.half_area() * right_count;
        }
        Box4 left;
        uint32_t left_count = 0;
        size_t best_i = m;
        for (size_t i = 0; i + 1 < m; ++i) {
          left.grow(bin[occupied[i]].bounds.box);
          left_count += bin[occupied[i]].count;
          const double cost = left.half_area() * left_count + scratch.right_cost[i];
          if (cost < best_cost) {
            best_cost = cost;
            best_i = i;
          }
        }
        if (best_i != m) {
          best_axis = a;
          best_bin = occupied[best_i];
          best = Split{};
          for (size_t i = 0; i < m; ++i) (i <= best_i ? best.left : best.right).grow(bin[occupied[i]].bounds);
        }
      }
      scratch.empty_bins(a);
    }
    if (best_axis < 0) return split_at(begin, halves_by_index(begin, end), end);
    best.mid = partition(begin, end,
                         [&](const BuildPrimitive& p) { return bin_of(p.centroid(best_axis), best_axis) <= best_bin; });
    return best;
  }

  // Full sweep SAH: every object partition along every axis, in centroid order. Exact where
  // binning approximates; O(n log n) per node. Kept to measure what binning costs (README).
  uint32_t sweep_split(uint32_t begin, uint32_t end, BinScratch& scratch) {
    const uint32_t n = end - begin;
    std::vector<double>& right_cost = scratch.right_cost;
    right_cost.resize(n);
    double best_cost = std::numeric_limits<double>::infinity();
    int best_axis = 0;
    uint32_t best_left = n / 2;
    for (int a = 0; a < 3; ++a) {
      std::vector<uint32_t>& sorted = scratch.sorted[a];  // places in [begin, end)
      sorted.resize(n);
      for (uint32_t i = 0; i < n; ++i) sorted[i] = begin + i;
      std::sort(sorted.begin(), sorted.end(), [&](uint32_t x, uint32_t y) {
        const float cx = prims[x].centroid(a), cy = prims[y].centroid(a);
        return cx < cy || (cx == cy && prims[x].index < prims[y].index);
      });
      Box4 right;
      for (uint32_t i = n; i-- > 1;) {
        right.grow(prims[sorted[i]].box());
        right_cost[i] = right.half_area() * (n - i);
      }
      Box4 left;
      for (uint32_t i = 1; i < n; ++i) {
        left.grow(prims[sorted[i - 1]].box());
        const double cost = left.half_area() * i + right_cost[i];
        if (cost < best_cost) {
          best_cost = cost;
          best_axis = a;
          best_left = i;
        }
      }
    }
    std::vector<BuildPrimitive> in_order(n);
    for (uint32_t i = 0; i < n; ++i) in_order[i] = prims[scratch.sorted[best_axis][i]];
    std::copy(in_order.begin(), in_order.end(), prims.begin() + begin);
    return begin + best_left;
  }

  // Appends the subtree over prims[begin, end), whose bounds are `range`, to `out`
  // depth-first; returns its depth.
  uint32_t build(NodeWriter& out, uint32_t begin, uint32_t end, uint32_t depth, const RangeBounds& range,
                 BinScratch& scratch) {
    const uint32_t self = out.add();
    out[self].box = range.box.aabb();
    if (end - begin <= options.max_leaf) {
      sort_by_index(begin, end);  // a leaf's primitives in index order, as the file lists them
      out[self].first = begin;
      out[self].count = end - begin;
      if (options.progress) options.progress->advance(end - begin);
      return 1;
    }
    const Split split_found = split(begin, end, depth, range, scratch);
    const uint32_t mid = split_found.mid;
    const RangeBounds& left = split_found.left;
    const RangeBounds& right = split_found.right;

    const bool parallel = end - begin >= kParallelGrain && spare_threads.fetch_sub(1) > 0;
    if (!parallel) {
      if (end - begin >= kParallelGrain) spare_threads.fetch_add(1);
      out[self].child[0] = out.size();
      const uint32_t d0 = build(out, begin, mid, depth + 1, left, scratch);
      out[self].child[1] = out.size();
      const uint32_t d1 = build(out, mid, end, depth + 1, right, scratch);
      return 1 + std::max(d0, d1);
    }
    out[self].child[0] = out.size();
    uint32_t d0 = 0, d1 = 0;
    if (out.in_place) {
      // Leaves of one primitive: the left subtree has exactly 2 (mid - begin) - 1 nodes, so
      // the right one's place is known now, and another thread writes it there.
      const uint32_t right_root = out.size() + 2 * (mid - begin) - 1;
      NodeWriter right_out{out.nodes, true, right_root};
      std::thread worker([&] {
        BinScratch own;
        d1 = build(right_out, mid, end, depth + 1, right, own);
      });
      d0 = build(out, begin, mid, depth + 1, left, scratch);
      worker.join();
      out[self].child[1] = right_root;
      out.next = right_out.next;
    } else {
      // Otherwise the right subtree goes to another thread, into its own vector, and is
      // appended after the left one: the same layout the sequential path produces.
      std::vector<BuildNode> right_nodes;
      NodeWriter right_out{&right_nodes, false, 0};
      std::thread worker([&] {
        BinScratch own;
        d1 = build(right_out, mid, end, depth + 1, right, own);
      });
      d0 = build(out, begin, mid, depth + 1, left, scratch);
      worker.join();
      const uint32_t offset = out.size();
      out[self].child[1] = offset;
      for (BuildNode n : right_nodes) {
        if (!n.leaf()) {
          n.child[0] += offset;
          n.child[1] += offset;
        }
        out[out.add()] = n;
      }
    }
    spare_threads.fetch_add(1);
    return 1 + std::max(d0, d1);
  }

  // The chunked build's top: the same splits as build(), down to nodes of at most
  // `chunk_primitives`, which stay leaves here (chunks) and are built one by one afterwards.
  // Sequential: the top is a few levels of whole-range passes, as in build(), whose threads
  // only start below the first split.
  void build_top(std::vector<BuildNode>& nodes, std::vector<TopChunk>& chunks, uint32_t begin, uint32_t end,
                 uint32_t depth, const RangeBounds& range, uint32_t chunk_primitives, BinScratch& scratch) {
    const uint32_t self = uint32_t(nodes.size());
    nodes.emplace_back();
    nodes[self].box = range.box.aabb();
    if (end - begin <= chunk_primitives) {
      nodes[self].first = begin;
      nodes[self].count = end - begin;
      chunks.push_back(TopChunk{begin, end, depth, range});
      return;
    }
    const Split split_found = split(begin, end, depth, range, scratch);
    const uint32_t mid = split_found.mid;
    const RangeBounds& left = split_found.left;
    const RangeBounds& right = split_found.right;
    nodes[self].child[0] = uint32_t(nodes.size());
    build_top(nodes, chunks, begin, mid, depth + 1, left, chunk_primitives, scratch);
    nodes[self].child[1] = uint32_t(nodes.size());
    build_top(nodes, chunks, mid, end, depth + 1, right, chunk_primitives, scratch);
  }
};

}  // namespace

Bvh build_sah(std::vector<Aabb> primitive_boxes, const BuildOptions& options) {
  if (primitive_boxes.empty()) throw std::invalid_argument("build_sah: no primitives");
  if (options.max_leaf < 1 || options.max_leaf > kMaxLeafPrimitives)
    throw std::invalid_argument("build_sah: leaf size out of range");
  const uint32_t n = uint32_t(primitive_boxes.size());
  Builder builder(primitive_boxes, options);
  // The builder has its own copy: free this one before the nodes come (a swap: assigning {}
  // would keep the capacity).
  std::vector<Aabb>().swap(primitive_boxes);
  Bvh bvh;
  // Leaves of one primitive (what the wide collapse starts from) make exactly 2n - 1 nodes,
  // every subtree's count known from its primitives: the nodes are written in place.
  const bool in_place = options.max_leaf == 1;
  if (in_place)
    bvh.nodes.resize(2 * size_t(n) - 1);
  else
    bvh.nodes.reserve(2 * size_t(n) / std::max(1u, options.max_leaf / 2) + 1);
  NodeWriter out{&bvh.nodes, in_place, 0};
  BinScratch scratch;
  bvh.depth = builder.build(out, 0, n, 1, builder.bounds(0, n), scratch);
  if (in_place && out.next != bvh.nodes.size()) throw std::logic_error("build_sah: node count");
  bvh.order.resize(n);
  for (uint32_t i = 0; i < n; ++i) bvh.order[i] = builder.prims[i].index;
  return bvh;
}

// The top, and what each chunk needs to be built again: the builder's records stay in the
// order the top's partitions left them, and each chunk is built on a copy of its range.
struct ChunkedBuild::State {
  BuildOptions options;
  Builder builder;
  std::vector<TopChunk> chunks;
  State(const std::vector<Aabb>& boxes, const BuildOptions& o) : options(o), builder(boxes, options) {}
};

ChunkedBuild::ChunkedBuild(std::vector<Aabb> primitive_boxes, const BuildOptions& options, uint32_t chunk_primitives) {
  if (primitive_boxes.empty()) throw std::invalid_argument("ChunkedBuild: no primitives");
  if (options.max_leaf < 1 || options.max_leaf > kMaxLeafPrimitives)
    throw std::invalid_argument("ChunkedBuild: leaf size out of range");
  if (chunk_primitives < options.max_leaf) throw std::invalid_argument("ChunkedBuild: a chunk must hold a leaf");
  const uint32_t n = uint32_t(primitive_boxes.size());
  state_ = std::make_unique<State>(primitive_boxes, options);
  std::vector<Aabb>().swap(primitive_boxes);
  Builder& b = state_->builder;
  BinScratch scratch;
  b.build_top(top_.nodes, state_->chunks, 0, n, 1, b.bounds(0, n), chunk_primitives, scratch);
  top_.depth = 0;  // filled by the chunks as they are built (chunk_depth)
  uint32_t c = 0;
  chunk_of_leaf_.assign(top_.nodes.size(), 0);
  for (uint32_t i = 0; i < top_.nodes.size(); ++i)
    if (top_.nodes[i].leaf()) chunk_of_leaf_[i] = c++;
}

ChunkedBuild::~ChunkedBuild() = default;

uint32_t ChunkedBuild::chunk_count() const { return uint32_t(state_->chunks.size()); }

uint32_t ChunkedBuild::chunk_begin(uint32_t c) const { return state_->chunks[c].begin; }

uint32_t ChunkedBuild::chunk_size(uint32_t c) const { return state_->chunks[c].end - state_->chunks[c].begin; }

uint32_t ChunkedBuild::chunk_depth(uint32_t c) const { return state_->chunks[c].depth; }

Bvh ChunkedBuild::chunk(uint32_t c) const {
  const TopChunk& chunk = state_->chunks[c];
  const std::vector<BuildPrimitive>& all = state_->builder.prims;
  Builder sub(std::vector<BuildPrimitive>(all.begin() + chunk.begin, all.begin() + chunk.end), state_->options);
  const uint32_t n = chunk.end - chunk.begin;
  Bvh bvh;
  const bool in_place = state_->options.max_leaf == 1;
  if (in_place)
    bvh.nodes.resize(2 * size_t(n) - 1);
  else
    bvh.nodes.reserve(2 * size_t(n) / std::max(1u, state_->options.max_leaf / 2) + 1);
  NodeWriter out{&bvh.nodes, in_place, 0};
  BinScratch scratch;
  // From the chunk's depth: the median-split rule counts from the root of the whole tree.
  bvh.depth = sub.build(out, 0, n, chunk.depth, chunk.range, scratch);
  if (in_place && out.next != bvh.nodes.size()) throw std::logic_error("ChunkedBuild: node count");
  bvh.order.resize(n);
  for (uint32_t i = 0; i < n; ++i) bvh.order[i] = sub.prims[i].index;
  return bvh;
}

}  // namespace qbvh16::compiler
