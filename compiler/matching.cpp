// matching.cpp - the greedy matching by locally dominant pairs, then augmenting paths in
// batches; both parallel, both independent of the thread count.
#include "matching.h"

#include <algorithm>
#include <atomic>

#include "parallel.h"

namespace qbvh16::compiler {
namespace {

// The order of candidate pairs: smallest perimeter first, ties by the lower triangle, then the
// higher (a strict total order: two triangles pair across one edge at most).
struct PairKey {
  double perimeter;
  uint32_t low, high;

  static PairKey of(const TriangleAdjacency& g, uint32_t t, int k) {
    const uint32_t u = g.neighbour[t][k];
    return PairKey{g.perimeter[t][k], std::min(t, u), std::max(t, u)};
  }
  bool operator<(const PairKey& o) const {
    if (perimeter != o.perimeter) return perimeter < o.perimeter;
    return low != o.low ? low < o.low : high < o.high;
  }
};

// The free neighbour of free triangle t across its smallest candidate pair, or kNoTriangle.
uint32_t best_free_neighbour(const TriangleAdjacency& g, const std::vector<uint32_t>& partner, uint32_t t) {
  int best = -1;
  PairKey best_key{};
  for (int k = 0; k < 3; ++k) {
    const uint32_t u = g.neighbour[t][k];
    if (u == kNoTriangle || partner[u] != kNoTriangle) continue;
    const PairKey key = PairKey::of(g, t, k);
    if (best < 0 || key < best_key) {
      best = k;
      best_key = key;
    }
  }
  return best < 0 ? kNoTriangle : g.neighbour[t][best];
}

}  // namespace

// A pair whose key is the smallest of all candidate pairs of both its triangles (with both
// free) is one that greedy order keeps: every smaller pair at either triangle is gone, each
// because one of its triangles was taken by a pair smaller still, which greedy order kept
// first. So rounds that keep every such "locally dominant" pair at once, then drop the pairs
// they block, end in the greedy matching itself (Preis 1999; Manne and Bisseling 2007), and a
// round's result depends only on the matching before it, not on the threads. Most triangles
// are matched in the first few rounds; once a round keeps little (a chain of rising
// perimeters keeps one pair a round), the pairs left are taken in key order, one by one, as
// the greedy rule says: the same result, without a long tail of rounds.
std::vector<uint32_t> greedy_matching(const TriangleAdjacency& g, unsigned threads) {
  const uint32_t n = uint32_t(g.neighbour.size());
  std::vector<uint32_t> partner(n, kNoTriangle), best(n, kNoTriangle);
  std::vector<uint32_t> active;  // free triangles that had a free neighbour
  for (uint32_t t = 0; t < n; ++t)
    if (g.has_candidate(t)) active.push_back(t);
  while (!active.empty()) {
    parallel_for(active.size(), threads, [&](uint64_t i) { best[active[i]] = best_free_neighbour(g, partner, active[i]); });
    std::atomic<uint64_t> kept{0};
    parallel_ranges(active.size(), threads, [&](uint64_t begin, uint64_t end) {
      uint64_t pairs = 0;
      for (uint64_t i = begin; i < end; ++i) {
        const uint32_t t = active[i], u = best[t];
        if (u == kNoTriangle || u < t || best[u] != t) continue;  // the lower triangle writes the pair
        partner[t] = u;
        partner[u] = t;
        ++pairs;
      }
      kept += pairs;
    });
    const size_t before = active.size();
    active.erase(std::remove_if(active.begin(), active.end(),
                                [&](uint32_t t) { return partner[t] != kNoTriangle || best[t] == kNoTriangle; }),
                 active.end());
    if (kept * 64 < before) break;  // few pairs a round from here: the rest one by one
  }
  struct Candidate {
    PairKey key;
    uint32_t t, u;
  };
  std::vector<Candidate> rest;
  for (const uint32_t t : active)
    for (int k = 0; k < 3; ++k) {
      const uint32_t u = g.neighbour[t][k];
      if (u != kNoTriangle && t < u && partner[u] == kNoTriangle) rest.push_back({PairKey::of(g, t, k), t, u});
    }
  std::sort(rest.begin(), rest.end(), [](const Candidate& a, const Candidate& b) { return a.key < b.key; });
  for (const Candidate& c : rest) {
    if (partner[c.t] != kNoTriangle || partner[c.u] != kNoTriangle) continue;
    partner[c.t] = c.u;
    partner[c.u] = c.t;
  }
  return partner;
}

namespace {

// One search's bookkeeping: which triangles it reached, and from which outer triangle, in a
// small open-addressing table (a search is bounded, so this stays far below the mesh's size).
class SearchTree {
 public:
  static constexpr uint32_t kOuterLimit = 512;  // outer triangles a search may gather

  SearchTree() : slot_(kSlots) {}

  void clear() {
    if (++generation_ == 0) {  // wrapped (a long-lived thread's 2^32nd search): start afresh
      for (Slot& slot : slot_) slot.generation = 0;
      generation_ = 1;
    }
  }
  // Adds t, reached from `from`, unless the tree holds it already; returns whether it was added.
  bool insert(uint32_t t, uint32_t from) {
    Slot& slot = slot_[find(t)];
    if (slot.generation == generation_) return false;
    slot = Slot{generation_, t, from};
    return true;
  }
  uint32_t reached_from(uint32_t t) const { return slot_[find(t)].from; }

 private:
  // Each outer triangle adds at most 3 * 2 to the tree (and the last round of a search may
  // go a few outer triangles past the limit): a quarter of the slots at most are used.
  static constexpr int kSlotBits = 14;
  static constexpr uint32_t kSlots = 1u << kSlotBits;
  static_assert(kSlots >= 4 * (1 + 6 * (kOuterLimit + 3)), "room for a search");

  struct Slot {
    uint32_t generation = 0;  // the search that filled it; older ones count as empty
    uint32_t key = 0, from = 0;
  };

  uint32_t find(uint32_t t) const {
    uint32_t s = (t * 0x9E3779B1u) >> (32 - kSlotBits);
    while (slot_[s].generation == generation_ && slot_[s].key != t) s = (s + 1) & (kSlots - 1);
    return s;
  }

  std::vector<Slot> slot_;
  uint32_t generation_ = 1;
};

// An augmenting path from lone triangle root: root - a1 = b1 - a2 = b2 - ... - ak, with
// ak lone (- shared edge, = pair). Stored as the a's, last first, each with the outer
// triangle it was reached from (root, b1, b2, ...). Empty if none was found.
struct AugmentingPath {
  std::vector<std::pair<uint32_t, uint32_t>> steps;  // (a, outer), from ak back to a1
};

// Breadth first from `root` over alternating paths, at most kOuterLimit outer triangles.
// Without blossom contraction a search can miss a path (odd cycles of the graph), never take
// an invalid one: every triangle enters the search tree once.
void find_augmenting_path(const TriangleAdjacency& g, const std::vector<uint32_t>& partner, uint32_t root,
                          SearchTree& tree, std::vector<uint32_t>& frontier, AugmentingPath& path) {
  path.steps.clear();
  tree.clear();
  frontier.assign(1, root);
  tree.insert(root, kNoTriangle);
  uint32_t end = kNoTriangle;
  for (size_t next = 0; next < frontier.size() && end == kNoTriangle && frontier.size() < SearchTree::kOuterLimit;
       ++next) {
    const uint32_t outer = frontier[next];
    for (const uint32_t a : g.neighbour[outer]) {
      if (a == kNoTriangle || !tree.insert(a, outer)) continue;
      const uint32_t b = partner[a];
      if (b == kNoTriangle) {  // a is lone: the path ends here
        end = a;
        break;
      }
      if (tree.insert(b, kNoTriangle)) frontier.push_back(b);
    }
  }
  for (uint32_t a = end; a != kNoTriangle;) {
    const uint32_t outer = tree.reached_from(a);
    path.steps.emplace_back(a, outer);
    a = outer == root ? kNoTriangle : partner[outer];
  }
}

// Re-pairs along the path: each a takes its outer triangle (whose old partner is the next a).
void repair_along(const AugmentingPath& path, std::vector<uint32_t>& partner) {
  for (const auto& [a, outer] : path.steps) {
    partner[a] = outer;
    partner[outer] = a;
  }
}

}  // namespace

// The lone triangles, in index order, in batches of a fixed size: each batch's searches run
// in parallel on the matching as the batch found it, then their paths are taken in root order.
// A path that meets a triangle an earlier path of the batch re-paired is stale (it may no
// longer alternate): its root goes to the front of the next batch, to be searched again then.
// (The batch's first path is never stale, so every batch makes progress.) What a batch does
// depends on the matching before it and on its roots alone, so the result does not depend on
// the threads.
void augment_matching(const TriangleAdjacency& g, std::vector<uint32_t>& partner, unsigned threads,
                      const std::function<void(double)>& done) {
  // Smaller batches waste fewer searches (a root paired by an earlier path of its batch, a
  // path gone stale) and leave fewer lone triangles; at 13.3M triangles (armadillo, 2
  // threads) 512 rather than 4096 cut the searches from 589k to 554k and the outer
  // triangles of the wasted ones from 4.6M to 2.6M, and left 63,300 lone rather than 64,564.
  constexpr size_t kBatch = 512;
  const uint32_t n = uint32_t(partner.size());
  std::vector<uint32_t> roots;
  for (uint32_t t = 0; t < n; ++t)
    if (partner[t] == kNoTriangle && g.has_candidate(t)) roots.push_back(t);
  std::vector<AugmentingPath> paths(kBatch);
  std::vector<uint32_t> touched_in(n, 0);  // the batch (counted from 1) that last re-paired a triangle
  std::vector<uint32_t> batch, deferred;
  size_t next_root = 0;
  for (uint32_t stamp = 1; next_root < roots.size() || !deferred.empty(); ++stamp) {
    batch.swap(deferred);
    deferred.clear();
    while (batch.size() < kBatch && next_root < roots.size()) batch.push_back(roots[next_root++]);
    // Searches differ in cost by a factor of hundreds (one that finds nothing goes to the
    // limit), so threads take them a few at a time.
    parallel_dynamic(batch.size(), threads, 16, [&](uint64_t i) {
      thread_local SearchTree tree;
      thread_local std::vector<uint32_t> frontier;
      if (partner[batch[i]] == kNoTriangle) find_augmenting_path(g, partner, batch[i], tree, frontier, paths[i]);
    });
    for (size_t i = 0; i < batch.size(); ++i) {
      const uint32_t root = batch[i];
      if (partner[root] != kNoTriangle) continue;  // paired before its search, or by an earlier path's end
      const AugmentingPath& path = paths[i];
      bool stale = touched_in[root] == stamp;
      for (const auto& [a, outer] : path.steps) stale = stale || touched_in[a] == stamp || touched_in[outer] == stamp;
      if (stale) {
        deferred.push_back(root);
        continue;
      }
      repair_along(path, partner);
      for (const auto& [a, outer] : path.steps) touched_in[a] = touched_in[outer] = stamp;
    }
    if (done) done(double(next_root - deferred.size()) / double(roots.size()));
  }
}

}  // namespace qbvh16::compiler
