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

#include "parallel.h"
#include "qbvh16/detail/decode.h"

namespace qbvh16::compiler {
namespace {

constexpr double kNever = std::numeric_limits<double>::infinity();
constexpr int kFrameMinExponent = kMinWideExponent;  // 2^e stays a normal float: q * 2^e exact
constexpr int kFrameMaxExponent = kMaxWideExponent;
constexpr uint32_t kChildQMax = 255;
// Subtrees of at least this many binary nodes may be solved on another thread.
constexpr uint32_t kParallelNodes = 1u << 16;
constexpr uint32_t ChunkCrownsNone = 0xFFFFFFFFu;  // ChunkCrowns::kNone

// What the dynamic programme decided for one binary node. cost(n, i) is the least SAH cost of
// n's subtree when it may occupy up to i child slots of the wide node above it (i = 1: n itself
// is one child, a leaf or a wide node of its own).
// - as_leaf: for i = 1, a leaf rather than a wide node;
// - fewer(i), i >= 2: cost(n, i) is cost(n, i - 1), n does not use slot i;
// - split(i), i >= 2 and not fewer: the left child gets split(i) of the i slots; split(1): of
//   the wide node's own `width` slots, when n becomes one.
// Packed in 32 bits (a split is below kMaxWideWidth: 3 bits), since two decisions per
// primitive are held at the collapse, the whole compile's peak of memory: 1 bit as_leaf,
// 7 bits fewer (i = 2..8), 8 splits of 3 bits (i = 1..8).
class Decision {
 public:
  bool as_leaf() const { return bits_ & 1u; }
  void set_as_leaf(bool leaf) { bits_ = (bits_ & ~1u) | uint32_t(leaf); }
  bool fewer(uint32_t i) const { return bits_ >> (i - 1) & 1u; }
  void set_fewer(uint32_t i) { bits_ |= 1u << (i - 1); }
  void set_fewer_all() { bits_ |= 0x7Fu << 1; }  // a leaf fills one slot whatever it is offered
  uint32_t split(uint32_t i) const { return bits_ >> (8 + 3 * (i - 1)) & 7u; }
  void set_split(uint32_t i, uint32_t k) {
    const uint32_t at = 8 + 3 * (i - 1);
    bits_ = (bits_ & ~(7u << at)) | (k & 7u) << at;
  }

 private:
  uint32_t bits_ = 0;
};
static_assert(sizeof(Decision) == 4 && kMaxWideWidth == 8, "a decision packs 8 slots in 32 bits");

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
    if (node.leaf()) return solve_leaf(n);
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
    return combine(n, left, right);
  }

  // A leaf fills one slot whatever it is offered, at its area times its primitives' cost.
  Costs solve_leaf(uint32_t n) {
    const BuildNode& leaf = binary.nodes[n];
    if (leaf.count > options.max_leaf)
      throw std::invalid_argument("collapse_wide: a binary leaf holds " + std::to_string(leaf.count) +
                                  " primitives, more than the wide leaves' " + std::to_string(options.max_leaf));
    primitives[n] = uint8_t(leaf.count);
    decisions[n].set_as_leaf(true);
    decisions[n].set_fewer_all();
    Costs cost;
    cost.fill(kNever);
    for (uint32_t i = 1; i <= options.width; ++i) cost[i] = leaf.box.half_area() * leaf.count * options.primitive_cost;
    return cost;
  }

  // A joined tree's (ChunkCrowns): the top's inner nodes solved here, each chunk's crown
  // already decided by the chunk's own collapse, its root's table in crown_root_cost.
  const std::vector<Costs>* crown_root_cost = nullptr;  // per joined node; used at crown roots
  const std::vector<uint32_t>* crown_chunk = nullptr;
  Costs solve_joined(uint32_t n) {
    if ((*crown_chunk)[n] != ChunkCrownsNone) return (*crown_root_cost)[n];
    const BuildNode& node = binary.nodes[n];
    const Costs left = solve_joined(node.child[0]);
    const Costs right = solve_joined(node.child[1]);
    return combine(n, left, right);
  }

  // The cost table of inner node n from its children's, filling decisions[n].
  Costs combine(uint32_t n, const Costs& left, const Costs& right) {
    const BuildNode& node = binary.nodes[n];
    const uint32_t width = options.width;
    const double area = node.box.half_area();
    Decision& d = decisions[n];
    Costs cost;
    cost.fill(kNever);
    primitives[n] = uint8_t(std::min(255u, uint32_t(primitives[node.child[0]]) + primitives[node.child[1]]));
    // i = 1: a wide node whose children share all `width` slots, or (small enough) a leaf.
    uint8_t k = 1;
    const double as_node = area * options.node_cost + distribute(left, right, width, &k);
    d.set_split(1, k);  // the split of the wide node's own slots, used when it becomes one
    if (n == 0) as_node_cost = as_node;
    const double as_leaf = primitives[n] <= options.max_leaf ? area * primitives[n] * options.primitive_cost : kNever;
    d.set_as_leaf(as_leaf <= as_node);  // a tie goes to the leaf: one fetch less
    cost[1] = d.as_leaf() ? as_leaf : as_node;
    for (uint32_t i = 2; i <= width; ++i) {
      uint8_t best_k = 0;
      const double split = distribute(left, right, i, &best_k);
      d.set_split(i, best_k);
      if (cost[i - 1] <= split) {
        cost[i] = cost[i - 1];
        d.set_fewer(i);
      } else {
        cost[i] = split;
      }
    }
    return cost;
  }
};

// A wide node's children as binary nodes, in slot order.
struct Members {
  uint32_t node[kMaxWideWidth];
  uint32_t count = 0;
  void push_back(uint32_t m) { node[count++] = m; }
};

struct Emitter {
  const Bvh& binary;
  const std::vector<Decision>& decisions;
  const std::vector<uint8_t>& primitives;
  WideTree& tree;
  uint32_t order_offset = 0;  // a chunk's: where its primitives begin in the whole order
  // A chunked build's crowns (ChunkCrowns below): their own first primitives, and where the
  // wide nodes inside a chunk are emitted from.
  struct ChunkCrowns* crowns = nullptr;
  // Whether tree.nodes already holds every node (emit_parallel), or grows as they are numbered.
  bool presized = false;

  // Where node m's primitives begin in the order: at its leftmost leaf's (the build lists a
  // subtree's primitives together, leaf by leaf from the left).
  uint32_t first_primitive(uint32_t m) const;
  bool past_crown(uint32_t n) const;  // a crown's cut node, whose children are not joined

  // The children that binary node n contributes when it may take `slots` slots.
  void gather(uint32_t n, uint32_t slots, Members& out) const {
    const Decision& d = decisions[n];
    while (slots > 1 && d.fewer(slots)) --slots;
    if (slots == 1) {
      out.push_back(n);
      return;
    }
    if (crowns && past_crown(n)) throw std::logic_error("collapse_wide_chunked: a gather went past a crown");
    const BuildNode& node = binary.nodes[n];
    gather(node.child[0], d.split(slots), out);
    gather(node.child[1], slots - d.split(slots), out);
  }
  // The children of the wide node that binary node n becomes.
  void members_of(uint32_t n, uint32_t width, Members& out) const {
    const BuildNode& node = binary.nodes[n];
    if (node.leaf()) {
      out.push_back(n);  // a root that is one leaf: one wide node with one child
      return;
    }
    const Decision& d = decisions[n];
    gather(node.child[0], d.split(1), out);
    gather(node.child[1], width - d.split(1), out);
  }
  bool inner_member(uint32_t m) const { return !decisions[m].as_leaf(); }

  // The wide nodes that binary node n, as a wide node, emits: itself and its wide descendants.
  uint32_t count_wide(uint32_t n, uint32_t width) const {
    Members members;
    members_of(n, width, members);
    uint32_t count = 1;
    for (uint32_t c = 0; c < members.count; ++c)
      if (inner_member(members.node[c])) count += count_wide(members.node[c], width);
    return count;
  }

  // Makes binary node n (an inner node chosen as a wide node) wide node `index`, and numbers
  // its inner children consecutively from `cursor` on (the file addresses them from one
  // base), advancing it; returns them, the first's index in *first.
  Members fill(uint32_t n, uint32_t index, uint32_t width, uint32_t& cursor, uint32_t* first) {
    Members members;
    members_of(n, width, members);
    WideBuildNode& w = tree.nodes[index];
    w.child_count = members.count;
    for (uint32_t c = 0; c < w.child_count; ++c) {
      const uint32_t m = members.node[c];
      WideChild& child = w.child[c];
      child.box = binary.nodes[m].box;
      w.box.grow(child.box);
      child.leaf = decisions[m].as_leaf();
      if (child.leaf) {
        child.index = order_offset + first_primitive(m);
        child.count = primitives[m];
      }
    }
    w.frame = wide_frame(w.box);
    for (uint32_t c = 0; c < w.child_count; ++c) w.q[c] = quantize_child_box(w.frame, w.child[c].box);
    Members inner;
    for (uint32_t c = 0; c < w.child_count; ++c) {
      if (w.child[c].leaf) continue;
      w.child[c].index = cursor + inner.count;
      inner.push_back(members.node[c]);
    }
    *first = cursor;
    cursor += inner.count;
    if (!presized) tree.nodes.resize(cursor);  // invalidates w
    return inner;
  }

  // Emits wide node `index` from binary node n and its wide descendants after it, depth
  // first, numbering from `cursor` on. Returns the depth below and including it.
  uint32_t emit(uint32_t n, uint32_t index, uint32_t width, uint32_t& cursor);
  uint32_t emit_here(uint32_t n, uint32_t index, uint32_t width, uint32_t& cursor) {
    uint32_t first = 0;
    const Members inner = fill(n, index, width, cursor, &first);
    uint32_t depth = 1;
    for (uint32_t c = 0; c < inner.count; ++c)
      depth = std::max(depth, 1 + emit(inner.node[c], first + c, width, cursor));
    return depth;
  }

  // The whole tree from the root, with the same numbering as emit(0, 0, ...), on `threads`:
  // the wide nodes of the first few levels find the subtrees below them (the tasks), whose
  // sizes, counted in parallel, place each one in the depth-first numbering; the top is then
  // filled, and the tasks emitted on the threads, each into its own range of the nodes.
  uint32_t emit_parallel(uint32_t width, unsigned threads) {
    uint32_t task_level = 2;  // the root's level is 1; the tasks are the wide nodes at this one
    for (uint64_t reach = width; reach < 64; reach *= width) ++task_level;
    std::vector<Task> tasks;
    find_tasks(0, 1, task_level, width, tasks);
    parallel_dynamic(tasks.size(), threads, 1, [&](uint64_t k) { tasks[k].count = count_wide(tasks[k].node, width); });
    uint32_t cursor = 1, next_task = 0, depth = 0;
    fill_top(0, 0, 1, task_level, width, cursor, tasks, next_task, depth);
    tree.nodes.resize(cursor);  // the last tasks' ranges
    presized = true;
    parallel_dynamic(tasks.size(), threads, 1, [&](uint64_t k) {
      Task& t = tasks[k];
      uint32_t at = t.cursor;
      t.depth = emit(t.node, t.index, width, at);
      if (at != t.cursor + t.count - 1) throw std::logic_error("collapse_wide: a subtree's count");
    });
    presized = false;
    for (const Task& t : tasks) depth = std::max(depth, task_level - 1 + t.depth);
    return depth;
  }

 private:
  // A subtree that emit_parallel gives a thread: binary node `node` as wide node `index`,
  // its `count` wide nodes but itself numbered from `cursor`.
  struct Task {
    uint32_t node, index, cursor, count, depth;
  };

  // The wide nodes at task_level, in depth-first order.
  void find_tasks(uint32_t n, uint32_t level, uint32_t task_level, uint32_t width, std::vector<Task>& tasks) const {
    if (level == task_level) {
      tasks.push_back(Task{n, 0, 0, 0, 0});
      return;
    }
    Members members;
    members_of(n, width, members);
    for (uint32_t c = 0; c < members.count; ++c)
      if (inner_member(members.node[c])) find_tasks(members.node[c], level + 1, task_level, width, tasks);
  }
  // emit_here for the levels above the tasks (the nodes growing as numbered): a task's
  // subtree is left to it, its range kept. `depth`: the deepest level filled.
  void fill_top(uint32_t n, uint32_t index, uint32_t level, uint32_t task_level, uint32_t width, uint32_t& cursor,
                std::vector<Task>& tasks, uint32_t& next_task, uint32_t& depth) {
    if (level == task_level) {
      Task& t = tasks[next_task++];
      t.index = index;
      t.cursor = cursor;
      cursor += t.count - 1;
      return;
    }
    depth = std::max(depth, level);
    uint32_t first = 0;
    const Members inner = fill(n, index, width, cursor, &first);
    for (uint32_t c = 0; c < inner.count; ++c)
      fill_top(inner.node[c], first + c, level + 1, task_level, width, cursor, tasks, next_task, depth);
  }
};

// The collapse of a chunked build (collapse_wide_chunked). Its dynamic programme and emission
// run on a joined tree: the top's nodes, with each chunk replaced by its crown, the binary
// nodes of its first kCrownLevels levels, whose decisions, counts and cost tables come from
// the chunk's own collapse. A wide node above the chunks gathers its children at most
// kMaxWideWidth - 1 levels below itself, so never past a crown; a wide node inside a chunk is
// emitted from the chunk's whole tree, built again (ChunkedBuild::chunk gives the same tree
// every time) when the emission first reaches it. Each chunk's wide nodes are emitted
// together (they are one subtree's), so each is built twice in all, but the first chunk,
// the last one solved and the first one emitted, once.
constexpr uint32_t kCrownLevels = kMaxWideWidth;

struct ChunkCrowns {
  const ChunkedBuild& build;
  const CollapseOptions& options;
  uint32_t top_nodes = 0;       // joined nodes below this are the top's (a chunk's root keeps its index)
  std::vector<uint32_t> chunk;  // per joined node: its chunk, or kNone (a top node)
  std::vector<uint32_t> local;  // its index in the chunk's tree
  std::vector<uint32_t> first;  // where its primitives begin in the whole order
  std::vector<uint8_t> cut;     // a crown's deepest level: its children are not joined
  static constexpr uint32_t kNone = ChunkCrownsNone;

  ChunkCrowns(const ChunkedBuild& b, const CollapseOptions& o) : build(b), options(o) {}

  // The chunk built again for the emission, and its decisions.
  uint32_t loaded = kNone;
  Bvh tree;
  std::unique_ptr<Collapser> collapser;

  // Emits chunk node `n` of the joined tree (an inner node chosen as a wide node) from its
  // chunk's whole tree.
  uint32_t emit(uint32_t n, uint32_t index, WideTree& out, uint32_t& cursor) {
    const uint32_t c = chunk[n];
    if (loaded != c) {
      collapser.reset();
      tree = build.chunk(c);
      collapser.reset(new Collapser{tree, options, std::vector<Decision>(tree.nodes.size()),
                                    std::vector<uint8_t>(tree.nodes.size())});
      collapser->spare_threads = int(std::max(1u, options.threads)) - 1;
      collapser->solve(0, uint32_t(tree.nodes.size()));
      loaded = c;
    }
    Emitter e{tree, collapser->decisions, collapser->primitives, out, build.chunk_begin(c)};
    return e.emit(local[n], index, options.width, cursor);
  }
};

bool Emitter::past_crown(uint32_t n) const { return crowns->cut[n] != 0; }

uint32_t Emitter::first_primitive(uint32_t m) const {
  if (crowns) return crowns->first[m];
  while (!binary.nodes[m].leaf()) m = binary.nodes[m].child[0];
  return binary.nodes[m].first;
}

uint32_t Emitter::emit(uint32_t n, uint32_t index, uint32_t width, uint32_t& cursor) {
  if (crowns && crowns->chunk[n] != ChunkCrowns::kNone) return crowns->emit(n, index, tree, cursor);
  return emit_here(n, index, width, cursor);
}

// The leaves of a wide tree: its nodes' leaf children.
uint64_t count_leaves(const WideTree& tree) {
  uint64_t leaves = 0;
  for (const WideBuildNode& w : tree.nodes)
    for (uint32_t c = 0; c < w.child_count; ++c) leaves += w.child[c].leaf;
  return leaves;
}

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

namespace {

void check_options(const CollapseOptions& options) {
  if (options.width < 2 || options.width > kMaxWideWidth)
    throw std::invalid_argument("collapse_wide: width must be 2.." + std::to_string(kMaxWideWidth));
  if (options.max_leaf < 1 || options.max_leaf > kMaxLeafPrimitives)
    throw std::invalid_argument("collapse_wide: max_leaf must be 1.." + std::to_string(kMaxLeafPrimitives));
}

// collapse_wide without the order, which the callers copy or move in.
WideTree collapse_nodes(const Bvh& binary, const CollapseOptions& options) {
  check_options(options);
  WideTree tree;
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
  if (options.threads > 1 && binary.nodes.size() >= kParallelNodes) {
    tree.depth = e.emit_parallel(options.width, options.threads);
  } else {
    uint32_t cursor = 1;
    tree.depth = e.emit(0, 0, options.width, cursor);
  }
  tree.leaf_count = count_leaves(tree);
  return tree;
}

}  // namespace

WideTree collapse_wide(const Bvh& binary, const CollapseOptions& options) {
  WideTree tree = collapse_nodes(binary, options);
  tree.order = binary.order;
  return tree;
}

WideTree collapse_wide(Bvh&& binary, const CollapseOptions& options) {
  WideTree tree = collapse_nodes(binary, options);
  tree.order = std::move(binary.order);
  std::vector<BuildNode>().swap(binary.nodes);  // freed here, before the next stage
  return tree;
}

WideTree collapse_wide_chunked(const ChunkedBuild& build, const CollapseOptions& options) {
  check_options(options);
  const Bvh& top = build.top();
  if (top.nodes.size() == 1) {  // one chunk: its tree is the whole tree
    const Bvh whole = build.chunk(0);
    return collapse_wide(whole, options);
  }
  using Costs = Collapser::Costs;
  ChunkCrowns crowns(build, options);
  crowns.top_nodes = uint32_t(top.nodes.size());
  Bvh joined;
  joined.nodes = top.nodes;
  std::vector<Decision> decisions(top.nodes.size());
  std::vector<uint8_t> primitives(top.nodes.size(), 0);
  std::vector<Costs> root_cost(top.nodes.size());
  crowns.chunk.assign(top.nodes.size(), ChunkCrowns::kNone);
  crowns.local.assign(top.nodes.size(), 0);
  crowns.first.assign(top.nodes.size(), 0);
  crowns.cut.assign(top.nodes.size(), 0);
  WideTree tree;
  uint64_t primitive_count = 0;
  for (const BuildNode& node : top.nodes) primitive_count += node.count;  // the chunks'
  tree.order.resize(primitive_count);

  // Each chunk once through its own collapse: its order, its root's cost table, and its crown.
  // From the last chunk to the first: the emission below starts with the first, which is then
  // kept rather than built a second time.
  for (uint32_t n = crowns.top_nodes; n-- > 0;) {
    if (!top.nodes[n].leaf()) continue;
    const uint32_t c = build.chunk_of_leaf(n), begin = build.chunk_begin(c);
    crowns.collapser.reset();
    crowns.tree = build.chunk(c);
    crowns.loaded = c;
    const Bvh& sub = crowns.tree;
    std::copy(sub.order.begin(), sub.order.end(), tree.order.begin() + begin);
    crowns.collapser.reset(new Collapser{sub, options, std::vector<Decision>(sub.nodes.size()),
                                         std::vector<uint8_t>(sub.nodes.size())});
    Collapser& cc = *crowns.collapser;
    cc.spare_threads = int(std::max(1u, options.threads)) - 1;
    root_cost[n] = cc.solve(0, uint32_t(sub.nodes.size()));
    Emitter walk{sub, cc.decisions, cc.primitives, tree};
    // The crown, depth first: (local node, joined node, level).
    std::vector<std::array<uint32_t, 3>> stack{{0, n, 0}};
    while (!stack.empty()) {
      const auto [l, j, level] = stack.back();
      stack.pop_back();
      BuildNode node = sub.nodes[l];
      if (node.leaf()) node.first += begin;
      decisions[j] = cc.decisions[l];
      primitives[j] = cc.primitives[l];
      crowns.chunk[j] = c;
      crowns.local[j] = l;
      crowns.first[j] = begin + walk.first_primitive(l);
      crowns.cut[j] = !node.leaf() && level + 1 == kCrownLevels;
      if (!node.leaf() && !crowns.cut[j]) {
        for (int k = 0; k < 2; ++k) {
          const uint32_t child = uint32_t(joined.nodes.size());
          joined.nodes.emplace_back();
          decisions.emplace_back();
          primitives.push_back(0);
          root_cost.emplace_back();
          crowns.chunk.push_back(c);
          crowns.local.push_back(0);
          crowns.first.push_back(0);
          crowns.cut.push_back(0);
          stack.push_back({sub.nodes[l].child[k], child, level + 1});
          node.child[k] = child;
        }
      }
      joined.nodes[j] = node;
    }
  }
  // The top's own first primitives, children before parents (they are stored after them).
  for (uint32_t n = crowns.top_nodes; n-- > 0;)
    if (crowns.chunk[n] == ChunkCrowns::kNone) crowns.first[n] = crowns.first[top.nodes[n].child[0]];

  Collapser joint{joined, options, std::move(decisions), std::move(primitives)};
  joint.crown_root_cost = &root_cost;
  joint.crown_chunk = &crowns.chunk;
  joint.solve_joined(0);
  const double root_area = joined.nodes[0].box.half_area();
  tree.sah_cost = root_area > 0 ? joint.as_node_cost / root_area : joint.as_node_cost;
  tree.nodes.emplace_back();
  Emitter e{joined, joint.decisions, joint.primitives, tree};
  e.crowns = &crowns;
  uint32_t cursor = 1;
  tree.depth = e.emit(0, 0, options.width, cursor);
  tree.leaf_count = count_leaves(tree);
  return tree;
}

}  // namespace qbvh16::compiler
