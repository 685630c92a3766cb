// lattice.cpp - the global lattice, then a fixed point: leaf shifts only grow, so it ends.
#include "lattice.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <limits>
#include <memory>
#include <stdexcept>
#include <string>

#include "parallel.h"

namespace qbvh16::compiler {
namespace {

// Vertices are kept this many cells inside [0, kLatticeCells], so that snapping to any step
// up to 2^kMaxLatticeShift stays within the range where float(n) is exact.
constexpr int64_t kMargin = int64_t(1) << kMaxLatticeShift;

int64_t round_to_multiple(double x, int64_t step) { return int64_t(std::llround(x / double(step))) * step; }

// Largest offset in steps of 2^shift that a quad coordinate can hold.
constexpr int64_t kReach = 32767;

VertexLattice make_lattice(const SourceMesh& mesh) {
  double lo[3], hi[3];
  for (int a = 0; a < 3; ++a) {
    lo[a] = std::numeric_limits<double>::infinity();
    hi[a] = -std::numeric_limits<double>::infinity();
  }
  for (const auto& p : mesh.positions)
    for (int a = 0; a < 3; ++a) {
      lo[a] = std::min(lo[a], p[a]);
      hi[a] = std::max(hi[a], p[a]);
    }
  double extent = 0;
  for (int a = 0; a < 3; ++a) extent = std::max(extent, hi[a] - lo[a]);
  // The smallest power of two that fits the scene into the cells left after the margins.
  const double usable = double(kLatticeCells - 4 * kMargin);
  int exponent = 0;
  std::frexp(std::max(extent / usable, double(std::numeric_limits<float>::min())), &exponent);
  float step = std::ldexp(1.0f, exponent);  // >= extent / usable
  VertexLattice l{};
  l.step = step;
  for (int a = 0; a < 3; ++a) {
    // Origin a margin below the scene, on the float grid (rounded down).
    float o = float(lo[a] - double(kMargin) * step);
    if (double(o) > lo[a] - double(kMargin) * step) o = std::nextafter(o, -std::numeric_limits<float>::infinity());
    l.origin[a] = o;
  }
  for (int a = 0; a < 3; ++a)
    if ((hi[a] - l.origin[a]) / step > double(kLatticeCells - kMargin))
      throw std::logic_error("vertex lattice does not cover the scene");
  return l;
}

}  // namespace

uint32_t shift_for_error(const SourceMesh& mesh, double max_error, double to_world) {
  const double cell = make_lattice(mesh).step;
  const double bound = 0.5 * std::sqrt(3.0) * cell;  // the snapping error of shift 0
  if (!(max_error >= bound)) {
    char text[160];
    std::snprintf(text, sizeof text, "error budget %.3g is below the vertex lattice's resolution %.3g", max_error * to_world,
                  bound * to_world);
    throw std::invalid_argument(text);
  }
  uint32_t shift = 0;
  while (shift < kMaxLatticeShift && bound * double(int64_t(2) << shift) <= max_error) ++shift;
  return shift;
}

LatticePlan plan_lattice(const SourceMesh& mesh, const std::vector<SourcePrimitive>& prims, const Bvh& bvh,
                         const std::vector<uint32_t>& leaf_nodes, uint32_t max_shift, unsigned threads,
                         uint32_t min_shift) {
  LatticePlan plan;
  plan.lattice = make_lattice(mesh);
  const VertexLattice& l = plan.lattice;
  const size_t vertex_count = mesh.positions.size();
  const size_t leaf_count = leaf_nodes.size();

  // Exact lattice coordinates (in cells, not yet integers) of every vertex.
  std::vector<std::array<double, 3>> cell(vertex_count);
  parallel_for(vertex_count, threads, [&](uint64_t v) {
    for (int a = 0; a < 3; ++a) cell[v][a] = (mesh.positions[v][a] - double(l.origin[a])) / double(l.step);
  });

  auto for_each_vertex = [&](size_t leaf, auto&& f) {
    const BuildNode& node = bvh.nodes[leaf_nodes[leaf]];
    for (uint32_t i = 0; i < node.count; ++i)
      for (uint32_t v : prims[bvh.order[node.first + i]].vertex) f(v);
  };

  // Start each leaf at the step its own extent needs (with room for the base's rounding); the
  // loop below then only raises the steps that snapping to neighbours' steps pushes over.
  std::vector<uint32_t> shift(leaf_count, std::min(min_shift, max_shift));
  parallel_for(leaf_count, threads, [&](uint64_t leaf) {
    double lo[3] = {INFINITY, INFINITY, INFINITY}, hi[3] = {-INFINITY, -INFINITY, -INFINITY};
    for_each_vertex(leaf, [&](uint32_t v) {
      for (int a = 0; a < 3; ++a) {
        lo[a] = std::min(lo[a], cell[v][a]);
        hi[a] = std::max(hi[a], cell[v][a]);
      }
    });
    double extent = 0;
    for (int a = 0; a < 3; ++a) extent = std::max(extent, hi[a] - lo[a]);
    while (shift[leaf] < kMaxLatticeShift && extent + 4.0 * double(int64_t(1) << shift[leaf]) >
                                                   2.0 * double(kReach) * double(int64_t(1) << shift[leaf]))
      ++shift[leaf];
  });
  plan.precise.assign(leaf_count, 0);
  for (size_t leaf = 0; leaf < leaf_count; ++leaf)
    if (shift[leaf] > max_shift) {
      shift[leaf] = max_shift;
      plan.precise[leaf] = 1;
    }
  // Each pass below is parallel over vertices or leaves; a vertex's step is the largest its
  // leaves ask for (an atomic maximum, whatever the order), so the plan does not depend on
  // the threads.
  std::unique_ptr<std::atomic<uint32_t>[]> vertex_shift(new std::atomic<uint32_t>[vertex_count]);
  plan.point.assign(vertex_count, {0, 0, 0});
  plan.leaves.resize(leaf_count);
  for (bool changed = true; changed;) {
    // A vertex takes the coarsest step of the leaves that hold it...
    parallel_for(vertex_count, threads, [&](uint64_t v) { vertex_shift[v].store(0, std::memory_order_relaxed); });
    parallel_for(leaf_count, threads, [&](uint64_t leaf) {
      for_each_vertex(leaf, [&](uint32_t v) {
        uint32_t seen = vertex_shift[v].load(std::memory_order_relaxed);
        while (seen < shift[leaf] && !vertex_shift[v].compare_exchange_weak(seen, shift[leaf], std::memory_order_relaxed)) {
        }
      });
    });
    parallel_for(vertex_count, threads, [&](uint64_t v) {
      const int64_t unit = int64_t(1) << vertex_shift[v].load(std::memory_order_relaxed);
      for (int a = 0; a < 3; ++a) plan.point[v][a] = int32_t(round_to_multiple(cell[v][a], unit));
    });
    // ...and a leaf whose snapped vertices no longer fit its offsets takes the next step up.
    std::atomic<bool> any_changed{false};
    parallel_for(leaf_count, threads, [&](uint64_t leaf) {
      int64_t lo[3] = {INT64_MAX, INT64_MAX, INT64_MAX}, hi[3] = {INT64_MIN, INT64_MIN, INT64_MIN};
      for_each_vertex(leaf, [&](uint32_t v) {
        for (int a = 0; a < 3; ++a) {
          lo[a] = std::min<int64_t>(lo[a], plan.point[v][a]);
          hi[a] = std::max<int64_t>(hi[a], plan.point[v][a]);
        }
      });
      const int64_t unit = int64_t(1) << shift[leaf];
      bool fits = true;
      LeafDecodeLattice& d = plan.leaves[leaf];
      d.shift = shift[leaf];
      for (int a = 0; a < 3; ++a) {
        d.base[a] = int32_t(round_to_multiple(0.5 * double(lo[a] + hi[a]), unit));
        fits = fits && hi[a] - d.base[a] <= kReach * unit && d.base[a] - lo[a] <= kReach * unit;
      }
      if (!fits && !plan.precise[leaf]) {  // a precise leaf's 32-bit offsets reach the whole lattice
        if (shift[leaf] == max_shift) {
          plan.precise[leaf] = 1;
        } else {
          ++shift[leaf];
        }
        any_changed.store(true, std::memory_order_relaxed);
      }
    });
    changed = any_changed.load();
  }
  return plan;
}

}  // namespace qbvh16::compiler
