// wide_bvh.cpp - collapsing sibling pairs into nodes of four children.
#include "qbvh16/detail/wide_bvh.h"

#include <type_traits>
#include <utility>

namespace qbvh16 {
namespace {

// One child of a pair, as the file stores it.
template <class Box>
struct Child {
  NodeInfo info;
  Box box;
};

template <class Box>
double surface_area(const Box& b) {
  const double e[3] = {double(b.hi[0]) - double(b.lo[0]), double(b.hi[1]) - double(b.lo[1]),
                       double(b.hi[2]) - double(b.lo[2])};
  return e[0] * e[1] + e[1] * e[2] + e[2] * e[0];
}

// A lane no ray enters: its child is kEmptyNode, which the traversal masks out.
template <class Node>
void clear_lane(Node& node, int lane) {
  for (int a = 0; a < 3; ++a) {
    node.lo[a][lane] = 0;
    node.hi[a][lane] = 0;
  }
  node.child[lane] = kEmptyNode;
}

// Node n takes the children of pair `pair`, then opens its inner children, largest box first,
// until it holds four; the inner children left become nodes of their own. Breadth first, so
// nodes near the root sit together in memory.
template <class Node, class Pair>
std::vector<Node, BlockAllocator<Node>> collapse(const Pair* pairs) {
  using Box = std::remove_cv_t<std::remove_reference_t<decltype(std::declval<const Pair&>().box[0])>>;
  std::vector<Node, BlockAllocator<Node>> nodes(1);
  std::vector<std::pair<uint32_t, uint32_t>> work = {{0, 0}};  // (pair, node)
  for (size_t w = 0; w < work.size(); ++w) {
    const auto [pair, n] = work[w];
    Child<Box> children[4];
    int count = 0;
    for (int c = 0; c < 2; ++c)
      if (pairs[pair].info[c] != kEmptyNode) children[count++] = {pairs[pair].info[c], pairs[pair].box[c]};
    while (count < 4) {
      int open = -1;
      for (int i = 0; i < count; ++i)
        if (!(children[i].info & kLeafBit) &&
            (open < 0 || surface_area(children[i].box) > surface_area(children[open].box)))
          open = i;
      if (open < 0) break;
      const Pair& p = pairs[children[open].info];
      int placed = 0;
      for (int c = 0; c < 2; ++c) {
        if (p.info[c] == kEmptyNode) continue;
        children[placed++ == 0 ? open : count++] = {p.info[c], p.box[c]};
      }
      if (placed == 0) children[open] = children[--count];  // an inner node of no children
    }
    Node node;
    for (int lane = 0; lane < 4; ++lane) {
      if (lane >= count) {
        clear_lane(node, lane);
        continue;
      }
      for (int a = 0; a < 3; ++a) {
        node.lo[a][lane] = children[lane].box.lo[a];
        node.hi[a][lane] = children[lane].box.hi[a];
      }
      if (children[lane].info & kLeafBit) {
        node.child[lane] = children[lane].info;
      } else {
        node.child[lane] = uint32_t(nodes.size());
        work.push_back({children[lane].info, uint32_t(nodes.size())});
        nodes.emplace_back();
      }
    }
    nodes[n] = node;
  }
  nodes.shrink_to_fit();  // the memory held is the memory reported (WideBvh::bytes)
  return nodes;
}

}  // namespace

WideBvh build_wide_bvh(const SceneView& view) {
  WideBvh wide;
  if (view.node_pair_count == 0) return wide;
  if (view.quantized)
    wide.q16 = collapse<WideNodeQ16>(view.pairs_q16);
  else
    wide.f32 = collapse<WideNodeF32>(view.pairs_f32);
  return wide;
}

}  // namespace qbvh16
