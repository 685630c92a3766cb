// wide_collapse_test.cpp - the SAH collapse into wide nodes and their 8-bit child boxes
// (compiler/wide_collapse.h), on CGAL's meshes and on random boxes.
#include <algorithm>
#include <cmath>
#include <functional>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "qbvh16/splitmix64.h"
#include "test_util.h"
#include "wide_collapse.h"

namespace qbvh16::test {
namespace {

using compiler::Aabb;
using compiler::CollapseOptions;
using compiler::WideTree;

// One box per source triangle.
std::vector<Aabb> triangle_boxes(const std::string& mesh) {
  const compiler::SourceMesh m = compiler::import_mesh(cgal_mesh(mesh));
  std::vector<Aabb> boxes(m.triangles.size());
  for (size_t t = 0; t < m.triangles.size(); ++t)
    for (uint32_t v : m.triangles[t]) {
      const float p[3] = {float(m.positions[v][0]), float(m.positions[v][1]), float(m.positions[v][2])};
      boxes[t].grow(p);
    }
  return boxes;
}

compiler::Bvh binary_tree(const std::vector<Aabb>& boxes) {
  compiler::BuildOptions o;
  o.max_leaf = 1;
  return compiler::build_sah(boxes, o);
}

bool contains(const Aabb& outer, const Aabb& inner) {
  for (int a = 0; a < 3; ++a)
    if (!(outer.lo[a] <= inner.lo[a] && inner.hi[a] <= outer.hi[a])) return false;
  return true;
}

// The SAH cost of a wide tree from its structure alone, as collapse_wide defines it.
double structure_cost(const WideTree& t, const CollapseOptions& o) {
  double cost = 0;
  for (const auto& n : t.nodes) {
    cost += n.box.half_area() * o.node_cost;
    for (uint32_t c = 0; c < n.child_count; ++c)
      if (n.child[c].leaf) cost += n.child[c].box.half_area() * n.child[c].count * o.primitive_cost;
  }
  return cost / t.nodes[0].box.half_area();
}

// A collapse by levels, the way the paper warns against: each wide node opens its largest inner
// binary child until it has `width` children; binary subtrees of at most max_leaf primitives
// that are reached become leaves. Its cost, for comparison.
double greedy_cost(const compiler::Bvh& b, const CollapseOptions& o) {
  std::vector<uint32_t> prims(b.nodes.size());
  for (size_t i = b.nodes.size(); i-- > 0;)
    prims[i] = b.nodes[i].leaf() ? b.nodes[i].count : prims[b.nodes[i].child[0]] + prims[b.nodes[i].child[1]];
  double cost = 0;
  std::function<void(uint32_t)> node = [&](uint32_t n) {
    cost += b.nodes[n].box.half_area() * o.node_cost;
    std::vector<uint32_t> kids = {b.nodes[n].child[0], b.nodes[n].child[1]};
    if (b.nodes[n].leaf()) kids = {n};
    for (;;) {
      int open = -1;
      for (size_t k = 0; k < kids.size(); ++k)
        if (!b.nodes[kids[k]].leaf() && prims[kids[k]] > o.max_leaf &&
            (open < 0 || b.nodes[kids[k]].box.half_area() > b.nodes[kids[open]].box.half_area()))
          open = int(k);
      if (open < 0 || kids.size() + 1 > o.width) break;
      const uint32_t m = kids[open];
      kids.erase(kids.begin() + open);
      kids.push_back(b.nodes[m].child[0]);
      kids.push_back(b.nodes[m].child[1]);
    }
    for (uint32_t k : kids) {
      if (prims[k] <= o.max_leaf)
        cost += b.nodes[k].box.half_area() * prims[k] * o.primitive_cost;
      else
        node(k);
    }
  };
  node(0);
  return cost / b.nodes[0].box.half_area();
}

class CollapseOnMesh : public ::testing::TestWithParam<std::tuple<std::string, uint32_t>> {};

TEST_P(CollapseOnMesh, IsAWideTreeOverEveryPrimitiveOnceWithConservativeChildBoxes) {
  const auto [mesh, width] = GetParam();
  const std::vector<Aabb> boxes = triangle_boxes(mesh);
  const compiler::Bvh binary = binary_tree(boxes);
  CollapseOptions o;
  o.width = width;
  const WideTree t = compiler::collapse_wide(binary, o);
  ASSERT_FALSE(t.nodes.empty());
  std::vector<int> seen(boxes.size(), 0);
  std::vector<int> referenced(t.nodes.size(), 0);
  uint64_t leaves = 0;
  for (size_t i = 0; i < t.nodes.size(); ++i) {
    const auto& n = t.nodes[i];
    ASSERT_GE(n.child_count, t.nodes.size() == 1 ? 1u : 2u) << "node " << i;
    ASSERT_LE(n.child_count, width);
    for (uint32_t c = 0; c < n.child_count; ++c) {
      const auto& ch = n.child[c];
      ASSERT_TRUE(contains(n.box, ch.box));
      // The 8-bit box holds the child's exact box, and is at most one step wider per side.
      const Aabb q = compiler::decode_child_box(n.frame, n.q[c]);
      ASSERT_TRUE(contains(q, ch.box)) << "node " << i << " child " << c << " is not conservative";
      for (int a = 0; a < 3; ++a) {
        const float s = n.frame.scale(a);
        EXPECT_LE(double(ch.box.lo[a]) - q.lo[a], 2.0 * s);
        EXPECT_LE(double(q.hi[a]) - ch.box.hi[a], 2.0 * s);
      }
      if (ch.leaf) {
        ++leaves;
        ASSERT_GE(ch.count, 1u);
        ASSERT_LE(ch.count, o.max_leaf);
        Aabb exact;
        for (uint32_t p = ch.index; p < ch.index + ch.count; ++p) {
          ++seen[t.order[p]];
          exact.grow(boxes[t.order[p]]);
        }
        for (int a = 0; a < 3; ++a) ASSERT_EQ(exact.lo[a], ch.box.lo[a]);
      } else {
        ASSERT_GT(ch.index, i) << "children after their parent";
        if (c > 0 && !n.child[c - 1].leaf) {
          ASSERT_EQ(ch.index, n.child[c - 1].index + 1) << "inner siblings consecutive";
        }
        ASSERT_LT(ch.index, t.nodes.size());
        ++referenced[ch.index];
      }
    }
  }
  EXPECT_EQ(leaves, t.leaf_count);
  for (size_t p = 0; p < seen.size(); ++p) ASSERT_EQ(seen[p], 1) << "primitive " << p;
  for (size_t i = 1; i < t.nodes.size(); ++i) ASSERT_EQ(referenced[i], 1) << "node " << i;
  // The reported cost is the tree's, and no worse than collapsing by levels.
  EXPECT_NEAR(t.sah_cost, structure_cost(t, o), 1e-9 * t.sah_cost);
  const double greedy = greedy_cost(binary, o);
  EXPECT_LE(t.sah_cost, greedy * (1 + 1e-12));
  std::printf("%s width %u: %zu nodes, %llu leaves (%.2f primitives each), depth %u, SAH %.2f (levels: %.2f)\n",
              mesh.c_str(), width, t.nodes.size(), (unsigned long long)t.leaf_count,
              double(boxes.size()) / double(t.leaf_count), t.depth, t.sah_cost, greedy);
}

INSTANTIATE_TEST_SUITE_P(Meshes, CollapseOnMesh,
                         ::testing::Combine(::testing::Values("bunny00.off", "fandisk.off", "armadillo.off"),
                                            ::testing::Values(4u, 8u)));

TEST(Collapse, IsDeterministicAndRejectsLeavesItCannotHold) {
  const std::vector<Aabb> boxes = triangle_boxes("bunny00.off");
  const compiler::Bvh binary = binary_tree(boxes);
  const WideTree a = compiler::collapse_wide(binary, {});
  const WideTree b = compiler::collapse_wide(binary, {});
  ASSERT_EQ(a.nodes.size(), b.nodes.size());
  for (size_t i = 0; i < a.nodes.size(); ++i)
    ASSERT_EQ(std::memcmp(&a.nodes[i], &b.nodes[i], sizeof(a.nodes[i])), 0) << "node " << i;
  compiler::BuildOptions fat;
  fat.max_leaf = 16;
  CollapseOptions o;
  o.max_leaf = 4;
  EXPECT_THROW(compiler::collapse_wide(compiler::build_sah(boxes, fat), o), std::invalid_argument);
  o.width = 9;
  EXPECT_THROW(compiler::collapse_wide(binary, o), std::invalid_argument);
}

// Whether two binary trees are the same tree: node for node from the two roots, boxes,
// counts and leaf ranges (b's leaves counting from b_first), and the two orders over them.
void expect_same_subtree(const compiler::Bvh& a, uint32_t na, const compiler::Bvh& b, uint32_t nb, uint32_t b_first,
                         uint32_t chunk_depth, uint32_t* depth_seen) {
  const compiler::BuildNode& x = a.nodes[na];
  const compiler::BuildNode& y = b.nodes[nb];
  for (int k = 0; k < 3; ++k) {
    ASSERT_EQ(x.box.lo[k], y.box.lo[k]);
    ASSERT_EQ(x.box.hi[k], y.box.hi[k]);
  }
  ASSERT_EQ(x.count, y.count);
  if (x.leaf()) {
    for (uint32_t i = 0; i < x.count; ++i) ASSERT_EQ(a.order[x.first + i], b.order[y.first + i]);
    ASSERT_EQ(x.first, b_first + y.first);
    *depth_seen = std::max(*depth_seen, chunk_depth);
    return;
  }
  for (int k = 0; k < 2; ++k) expect_same_subtree(a, x.child[k], b, y.child[k], b_first, chunk_depth + 1, depth_seen);
}

// The chunked build is build_sah's tree, cut: its top, then each chunk's subtree below the
// top's leaf for it, every time a chunk is built.
TEST(ChunkedBuild, IsTheWholeBuildInPieces) {
  const std::vector<Aabb> boxes = triangle_boxes("bunny00.off");
  for (const uint32_t max_leaf : {1u, 4u})
    for (const uint32_t chunk : {5u, 300u, 4000u, 1u << 20})
      for (const unsigned threads : {1u, 3u}) {
        compiler::BuildOptions o;
        o.max_leaf = max_leaf;
        o.threads = threads;
        const compiler::Bvh whole = compiler::build_sah(boxes, o);
        if (chunk < max_leaf) continue;
        const compiler::ChunkedBuild pieces(boxes, o, chunk);
        const compiler::Bvh& top = pieces.top();
        uint32_t leaves = 0, depth = 0;
        // Walk the two trees together: top nodes, then a chunk's subtree at each top leaf.
        std::function<void(uint32_t, uint32_t, uint32_t)> walk = [&](uint32_t t, uint32_t w, uint32_t level) {
          const compiler::BuildNode& x = top.nodes[t];
          const compiler::BuildNode& y = whole.nodes[w];
          for (int k = 0; k < 3; ++k) ASSERT_EQ(x.box.lo[k], y.box.lo[k]);
          if (!x.leaf()) {
            ASSERT_FALSE(y.leaf());
            walk(x.child[0], y.child[0], level + 1);
            walk(x.child[1], y.child[1], level + 1);
            return;
          }
          const uint32_t c = pieces.chunk_of_leaf(t);
          EXPECT_EQ(c, leaves++) << "chunks in left-to-right order";
          ASSERT_LE(x.count, chunk);
          EXPECT_EQ(pieces.chunk_depth(c), level);
          const compiler::Bvh sub = pieces.chunk(c);
          const compiler::Bvh again = pieces.chunk(c);
          ASSERT_EQ(sub.nodes.size(), again.nodes.size());
          ASSERT_EQ(sub.order, again.order);
          EXPECT_EQ(pieces.chunk_begin(c), x.first);
          expect_same_subtree(whole, w, sub, 0, x.first, level, &depth);
        };
        walk(0, 0, 1);
        EXPECT_EQ(leaves, pieces.chunk_count());
        EXPECT_EQ(depth, whole.depth) << "max_leaf " << max_leaf << " chunk " << chunk;
        EXPECT_EQ(chunk >= boxes.size(), pieces.chunk_count() == 1);
      }
}

void expect_same_wide_tree(const WideTree& a, const WideTree& b) {
  ASSERT_EQ(a.nodes.size(), b.nodes.size());
  ASSERT_EQ(a.order, b.order);
  EXPECT_EQ(a.depth, b.depth);
  EXPECT_EQ(a.leaf_count, b.leaf_count);
  EXPECT_EQ(a.sah_cost, b.sah_cost);
  for (size_t i = 0; i < a.nodes.size(); ++i) {
    const compiler::WideBuildNode &x = a.nodes[i], &y = b.nodes[i];
    ASSERT_EQ(x.child_count, y.child_count) << "node " << i;
    for (int k = 0; k < 3; ++k) {
      ASSERT_EQ(x.box.lo[k], y.box.lo[k]) << "node " << i;
      ASSERT_EQ(x.box.hi[k], y.box.hi[k]) << "node " << i;
      ASSERT_EQ(x.frame.origin[k], y.frame.origin[k]) << "node " << i;
      ASSERT_EQ(x.frame.exponent[k], y.frame.exponent[k]) << "node " << i;
    }
    for (uint32_t c = 0; c < x.child_count; ++c) {
      ASSERT_EQ(x.child[c].leaf, y.child[c].leaf) << "node " << i << " child " << c;
      ASSERT_EQ(x.child[c].index, y.child[c].index) << "node " << i << " child " << c;
      ASSERT_EQ(x.child[c].count, y.child[c].count) << "node " << i << " child " << c;
      for (int k = 0; k < 3; ++k) {
        ASSERT_EQ(x.child[c].box.lo[k], y.child[c].box.lo[k]);
        ASSERT_EQ(x.child[c].box.hi[k], y.child[c].box.hi[k]);
        ASSERT_EQ(x.q[c].lo[k], y.q[c].lo[k]);
        ASSERT_EQ(x.q[c].hi[k], y.q[c].hi[k]);
      }
    }
  }
}

// Collapsed chunk by chunk, the tree is collapse_wide's of the whole build, node for node:
// chunks down to a few primitives (the wide nodes above them then gather children from
// inside several chunks' crowns), every width and leaf size, several thread counts.
TEST(ChunkedCollapse, IsTheWholeCollapse) {
  for (const char* mesh : {"bunny00.off", "fandisk.off"}) {
    const std::vector<Aabb> boxes = triangle_boxes(mesh);
    compiler::BuildOptions b;
    b.max_leaf = 1;
    const compiler::Bvh whole = compiler::build_sah(boxes, b);
    for (const uint32_t width : {2u, 8u})
      for (const uint32_t max_leaf : {1u, 6u})
        for (const uint32_t chunk : {1u, 3u, 40u, 2000u}) {
          CollapseOptions o;
          o.width = width;
          o.max_leaf = max_leaf;
          const WideTree expected = compiler::collapse_wide(whole, o);
          for (const unsigned threads : {1u, 3u}) {
            b.threads = o.threads = threads;
            const compiler::ChunkedBuild pieces(boxes, b, chunk);
            SCOPED_TRACE(std::string(mesh) + " width " + std::to_string(width) + " leaf " + std::to_string(max_leaf) +
                         " chunk " + std::to_string(chunk) + " (" + std::to_string(pieces.chunk_count()) +
                         " chunks), threads " + std::to_string(threads));
            expect_same_wide_tree(compiler::collapse_wide_chunked(pieces, o), expected);
          }
        }
  }
}

// On several threads the wide nodes are emitted in parallel (subtrees below the first levels
// placed by their counted sizes): the same tree, node for node, as on one thread. The mesh's
// binary tree is above the size from which the emission runs in parallel.
TEST(Collapse, IsTheSameTreeOnEveryThreadCount) {
  const std::vector<Aabb> boxes = triangle_boxes("refined_elephant.off");
  const compiler::Bvh binary = binary_tree(boxes);
  ASSERT_GE(binary.nodes.size(), 1u << 16);
  for (const uint32_t width : {2u, 4u, 8u}) {
    CollapseOptions o;
    o.width = width;
    o.max_leaf = 6;
    const WideTree expected = compiler::collapse_wide(binary, o);
    for (const unsigned threads : {2u, 5u}) {
      o.threads = threads;
      SCOPED_TRACE("width " + std::to_string(width) + ", threads " + std::to_string(threads));
      expect_same_wide_tree(compiler::collapse_wide(binary, o), expected);
    }
  }
}

// A scene of one primitive still gets a wide node above its leaf; a few primitives apart are
// leaves of their own under the root (a node's cost is paid once, a leaf's area per primitive).
TEST(Collapse, SmallScenesHaveOneNode) {
  std::vector<Aabb> boxes(3);
  for (int i = 0; i < 3; ++i) {
    const float p[3] = {float(2 * i), 0.0f, 1.0f}, q[3] = {float(2 * i) + 0.5f, 1.0f, 2.0f};
    boxes[i].grow(p);
    boxes[i].grow(q);
  }
  const WideTree one = compiler::collapse_wide(binary_tree({boxes[0]}), {});
  ASSERT_EQ(one.nodes.size(), 1u);
  ASSERT_EQ(one.nodes[0].child_count, 1u);
  EXPECT_TRUE(one.nodes[0].child[0].leaf);
  const WideTree three = compiler::collapse_wide(binary_tree(boxes), {});
  ASSERT_EQ(three.nodes.size(), 1u);
  ASSERT_EQ(three.nodes[0].child_count, 3u);
  for (uint32_t c = 0; c < 3; ++c) EXPECT_EQ(three.nodes[0].child[c].count, 1u);
}

// Child boxes anywhere in float range, flat ones and far from the origin included: the decode
// always holds the box, and the frame's last step reaches the node's box.
TEST(ChildBoxes, AreConservativeForRandomBoxes) {
  SplitMix64 rng{7};
  auto uniform = [&] { return float(rng.next() >> 40) / float(1 << 24); };
  for (int trial = 0; trial < 20000; ++trial) {
    const float magnitude = std::ldexp(1.0f, int(rng.next() % 60) - 30);
    const float offset = (uniform() - 0.5f) * magnitude * float(1 << (rng.next() % 20));
    Aabb node;
    std::vector<Aabb> children(1 + rng.next() % 8);
    for (Aabb& c : children) {
      float p[3], q[3];
      for (int a = 0; a < 3; ++a) {
        p[a] = offset + uniform() * magnitude;
        q[a] = (rng.next() % 4 == 0) ? p[a] : p[a] + uniform() * magnitude;  // some flat
      }
      c.grow(p);
      c.grow(q);
      node.grow(c);
    }
    const compiler::WideFrame f = compiler::wide_frame(node);
    for (const Aabb& c : children) {
      const Aabb d = compiler::decode_child_box(f, compiler::quantize_child_box(f, c));
      ASSERT_TRUE(contains(d, c)) << "trial " << trial;
    }
    const Aabb reach = compiler::decode_child_box(f, compiler::QuantizedChildBox{{0, 0, 0}, {255, 255, 255}});
    for (int a = 0; a < 3; ++a) {
      ASSERT_EQ(reach.lo[a], node.lo[a]);
      ASSERT_GE(reach.hi[a], node.hi[a]) << "trial " << trial;
      // The smallest such scale: half of it would not reach (unless at the exponent floor).
      if (f.exponent[a] > -126) {
        const float half = f.scale(a) / 2;
        EXPECT_LT(node.lo[a] + 255.0f * half, node.hi[a]) << "trial " << trial << " axis " << a;
      }
    }
  }
}

}  // namespace
}  // namespace qbvh16::test
