// cracks.cpp - gaps at shared vertices and leaking rays, measured against the source mesh.
#include "cracks.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <limits>
#include <unordered_map>

#include "qbvh16/detail/decode.h"
#include "qbvh16/detail/traverse.h"
#include "qbvh16/splitmix64.h"

namespace qbvh16::validate {
namespace {

using Vec = std::array<double, 3>;
constexpr uint32_t kNone = 0xFFFFFFFFu;
constexpr double kPi = 3.14159265358979323846;

Vec sub(const Vec& a, const Vec& b) { return {a[0] - b[0], a[1] - b[1], a[2] - b[2]}; }
Vec add(const Vec& a, const Vec& b) { return {a[0] + b[0], a[1] + b[1], a[2] + b[2]}; }
Vec scale(const Vec& a, double s) { return {a[0] * s, a[1] * s, a[2] * s}; }
double dot(const Vec& a, const Vec& b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
double length(const Vec& a) { return std::sqrt(dot(a, a)); }
Vec cross(const Vec& a, const Vec& b) {
  return {a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]};
}
Vec to_vec(const float p[3]) { return {p[0], p[1], p[2]}; }
// A decoded point (local space) in world coordinates: the frame's transform, if the file has one.
Vec world(const Scene& scene, const float p[3]) {
  const std::array<double, 3> w = scene.to_world(p);
  return {w[0], w[1], w[2]};
}
// A world point in the file's local space, in double.
Vec to_local(const SceneView& v, const Vec& p) {
  Vec out;
  for (int a = 0; a < 3; ++a) out[a] = (p[a] - v.frame_origin[a]) * v.frame_to_local;
  return out;
}
Vec unit_normal(const Vec& p0, const Vec& p1, const Vec& p2) {
  const Vec n = cross(sub(p1, p0), sub(p2, p0));
  const double len = length(n);
  return len > 0 ? scale(n, 1 / len) : Vec{0, 0, 0};  // 0: degenerate
}
bool same_bits(const float a[3], const float b[3]) { return std::memcmp(a, b, 3 * sizeof(float)) == 0; }

// The project's generator (splitmix64.h) with the draws the leak rays need.
struct Random : SplitMix64 {
  explicit Random(uint64_t seed) : SplitMix64{seed} {}
  uint64_t below(uint64_t n) { return uint64_t(uniform() * double(n)); }
  Vec unit_vector() {  // uniform on the sphere (Archimedes: z is uniform)
    const double z = 2 * uniform() - 1, phi = 2 * kPi * uniform();
    const double r = std::sqrt(std::max(0.0, 1 - z * z));
    return {r * std::cos(phi), r * std::sin(phi), z};
  }
};

// --- The source mesh's topology --------------------------------------------------------------

struct Edge {
  uint32_t a, b;        // a < b
  uint32_t tri[2];      // its two source triangles
};

struct Topology {
  std::vector<uint32_t> uses;                   // source triangles using each vertex
  std::vector<uint32_t> fan_begin, fan;         // vertex -> its triangles (CSR)
  std::vector<Edge> interior_edges;             // edges of exactly two triangles
  std::vector<uint32_t> interior_vertices;      // shared vertices all of whose edges are interior
};

// The distinct corners of a triangle (a repeated index counts its vertex once).
int distinct_corners(const std::array<uint32_t, 3>& tri, uint32_t out[3]) {
  int n = 0;
  for (int k = 0; k < 3; ++k)
    if (std::find(out, out + n, tri[k]) == out + n) out[n++] = tri[k];
  return n;
}

Topology source_topology(const SourceGeometry& m) {
  Topology t;
  const size_t nv = m.positions.size();
  t.uses.assign(nv, 0);
  uint32_t corners[3];
  for (const auto& tri : m.triangles)
    for (int k = 0, n = distinct_corners(tri, corners); k < n; ++k) ++t.uses[corners[k]];
  t.fan_begin.assign(nv + 1, 0);
  for (size_t v = 0; v < nv; ++v) t.fan_begin[v + 1] = t.fan_begin[v] + t.uses[v];
  t.fan.resize(t.fan_begin[nv]);
  std::vector<uint32_t> fill(t.fan_begin.begin(), t.fan_begin.end() - 1);
  for (uint32_t i = 0; i < m.triangles.size(); ++i) {
    const auto& tri = m.triangles[i];
    for (int k = 0, n = distinct_corners(tri, corners); k < n; ++k) t.fan[fill[corners[k]]++] = i;
  }

  // Edges as (a << 32 | b, triangle), sorted: each run is one edge and its triangles.
  std::vector<std::pair<uint64_t, uint32_t>> edges;
  edges.reserve(3 * m.triangles.size());
  std::vector<uint8_t> on_open_edge(nv, 0);  // boundary, non-manifold or degenerate
  for (uint32_t i = 0; i < m.triangles.size(); ++i) {
    const auto& tri = m.triangles[i];
    for (int k = 0; k < 3; ++k) {
      const uint32_t a = std::min(tri[k], tri[(k + 1) % 3]), b = std::max(tri[k], tri[(k + 1) % 3]);
      if (a == b)
        on_open_edge[a] = 1;
      else
        edges.emplace_back(uint64_t(a) << 32 | b, i);
    }
  }
  std::sort(edges.begin(), edges.end());
  for (size_t i = 0; i < edges.size();) {
    size_t j = i;
    while (j < edges.size() && edges[j].first == edges[i].first) ++j;
    const uint32_t a = uint32_t(edges[i].first >> 32), b = uint32_t(edges[i].first);
    if (j - i == 2 && edges[i].second != edges[i + 1].second)
      t.interior_edges.push_back({a, b, {edges[i].second, edges[i + 1].second}});
    else
      on_open_edge[a] = on_open_edge[b] = 1;
    i = j;
  }
  for (uint32_t v = 0; v < nv; ++v)
    if (t.uses[v] >= 2 && !on_open_edge[v]) t.interior_vertices.push_back(v);
  return t;
}

// --- A grid of points ------------------------------------------------------------------------
//
// A uniform grid hashed by cell, rather than CGAL's kd-tree: the queries are points a decode
// error away from a source point, so one cell and its neighbours almost always settle them,
// and the grid keeps CGAL out of this file (its headers cost more compile time than this whole
// file). Cell size 2 * diagonal / sqrt(points): points spread over a surface of about
// diagonal^2 of area are about diagonal / sqrt(points) apart, so a cell holds a few of them.

class PointGrid {
 public:
  PointGrid(const std::vector<Vec>& points, const Vec& lo, const Vec& hi) : lo_(lo) {
    const double diag = length(sub(hi, lo));
    cell_ = diag > 0 ? 2 * diag / std::sqrt(double(std::max<size_t>(points.size(), 1))) : 1.0;
    for (int a = 0; a < 3; ++a) {
      // At most 2^20 cells an axis, so a cell key packs into 64 bits.
      cell_ = std::max(cell_, (hi[a] - lo[a]) / double(1 << 20));
    }
    for (int a = 0; a < 3; ++a) cells_[a] = int64_t(std::floor((hi[a] - lo[a]) / cell_)) + 1;
    std::vector<std::pair<uint64_t, uint32_t>> keyed(points.size());
    for (uint32_t i = 0; i < points.size(); ++i) {
      const auto c = cell_of(points[i]);
      keyed[i] = {key(c[0], c[1], c[2]), i};
    }
    std::sort(keyed.begin(), keyed.end());
    order_.resize(keyed.size());
    for (size_t i = 0; i < keyed.size(); ++i) {
      order_[i] = keyed[i].second;
      if (i == 0 || keyed[i].first != keyed[i - 1].first) ranges_[keyed[i].first] = {uint32_t(i), uint32_t(i)};
      ranges_[keyed[i].first].second = uint32_t(i + 1);
    }
  }

  // Calls visit(i) for every point i that may lie within reach() of p, nearest cells first,
  // until every cell left is farther than reach() (which visit may shrink as it goes).
  template <class Visit, class Reach>
  void search(const Vec& p, Visit&& visit, Reach&& reach) const {
    const auto c = cell_of(p);
    int64_t last_ring = 0;  // beyond it every cell lies outside the grid
    for (int a = 0; a < 3; ++a) last_ring = std::max({last_ring, std::abs(c[a]), std::abs(c[a] - (cells_[a] - 1))});
    for (int64_t r = 0; r <= last_ring; ++r) {
      scan_ring(p, c, r, visit, reach);
      // Every cell of a later ring is at least r cells away from p's cell, so at least r * cell.
      if (reach() <= double(r) * cell_) break;
    }
  }

 private:
  std::array<int64_t, 3> cell_of(const Vec& p) const {
    std::array<int64_t, 3> c;
    for (int a = 0; a < 3; ++a) {
      const double x = std::floor((p[a] - lo_[a]) / cell_);
      c[a] = int64_t(std::clamp(x, -double(1 << 22), double(1 << 22)));
    }
    return c;
  }

  static uint64_t key(int64_t x, int64_t y, int64_t z) {
    return uint64_t(x) << 42 | uint64_t(y) << 21 | uint64_t(z);
  }

  template <class Visit, class Reach>
  void scan_ring(const Vec& p, const std::array<int64_t, 3>& c, int64_t r, Visit& visit, Reach& reach) const {
    for (int64_t dx = -r; dx <= r; ++dx)
      for (int64_t dy = -r; dy <= r; ++dy)
        for (int64_t dz = -r; dz <= r; ++dz) {
          if (std::max({std::abs(dx), std::abs(dy), std::abs(dz)}) != r) continue;  // inner rings: done
          const int64_t x = c[0] + dx, y = c[1] + dy, z = c[2] + dz;
          if (x < 0 || y < 0 || z < 0 || x >= cells_[0] || y >= cells_[1] || z >= cells_[2]) continue;
          const double limit = reach();
          if (box_distance2(p, x, y, z) > limit * limit) continue;
          const auto it = ranges_.find(key(x, y, z));
          if (it == ranges_.end()) continue;
          for (uint32_t i = it->second.first; i < it->second.second; ++i) visit(order_[i]);
        }
  }

  double box_distance2(const Vec& p, int64_t x, int64_t y, int64_t z) const {
    const int64_t c[3] = {x, y, z};
    double d2 = 0;
    for (int a = 0; a < 3; ++a) {
      const double lo = lo_[a] + double(c[a]) * cell_, hi = lo + cell_;
      const double d = p[a] < lo ? lo - p[a] : (p[a] > hi ? p[a] - hi : 0.0);
      d2 += d * d;
    }
    return d2;
  }

  Vec lo_;
  double cell_ = 1;
  int64_t cells_[3] = {1, 1, 1};
  std::vector<uint32_t> order_;  // point indices sorted by cell
  std::unordered_map<uint64_t, std::pair<uint32_t, uint32_t>> ranges_;  // cell -> [begin, end) of order_
};

// --- Matching decoded triangles to source triangles -------------------------------------------
//
// Without --keep-ids the file does not say which source vertex a copy came from. Matching each
// copy to its nearest source vertex confuses vertices that lie closer together than the decode
// error (a CAD mesh's split seams): copies of one are taken for the other and a watertight file
// shows gaps it does not have. A whole triangle is far less ambiguous: the compiler stores every
// source triangle once, as a cyclic rotation of its corners (a quad (v0, v1, v2, v3) holds two
// source triangles as (v0, v1, v2) and (v0, v2, v3), quads.cpp, with their winding), so each
// decoded triangle goes to the source triangle and rotation whose corners lie nearest: the
// smallest largest corner distance, then the smallest sum, then the lowest index. The
// true source triangle lies within the decode error on every corner, so no match reaches
// farther than that.
//
// Where another source triangle, with other vertices, also fits within the decode error (two
// triangles closer together than that: duplicated faces on
// near-coincident vertices, slivers whose corners decoding can swap), the file cannot tell which
// it stores. Such a match is AMBIGUOUS: its copies still say where the vertices decode (for the
// leak rays), but never count as a gap.

struct Copy {
  uint32_t vertex;
  float p[3];
  bool ambiguous;  // only from ambiguous matches
};

bool skipped(const Scene& scene, uint32_t id) {
  // The second triangle of a lone quad repeats v2: it is not a triangle of the source.
  return scene.is_absent(id);
}

struct Matching {
  std::vector<Copy> copies;                         // sorted by vertex, then bits; unique
  std::vector<std::array<uint32_t, 3>> corners;     // per triangle id: source vertices, kNone if skipped
  double max_distance = 0;
  uint64_t copy_count = 0;
  uint64_t ambiguous = 0;                           // decoded triangles matched ambiguously
  bool by_ids = false;                              // the file's SourceTriangleIds said
};

// One candidate: source triangle `tri` read from corner `rotation` on.
struct TriangleMatch {
  uint32_t tri = kNone;
  int rotation = 0;
  double cost = INFINITY, sum = INFINITY;  // largest and summed corner distance
  bool better_than(const TriangleMatch& o) const {
    if (cost != o.cost) return cost < o.cost;
    if (sum != o.sum) return sum < o.sum;
    return tri != o.tri ? tri < o.tri : rotation < o.rotation;
  }
};

class TriangleMatcher {
 public:
  TriangleMatcher(const SourceGeometry& source, const Vec& lo, const Vec& hi)
      : source_(source), centroids_(centroids(source)), grid_(centroids_, lo, hi) {}

  // The nearest source triangle and rotation to the decoded corners w.
  TriangleMatch nearest(const Vec w[3]) const {
    TriangleMatch best;
    // A candidate's corners are each within its cost of w's, so its centroid is within its
    // cost of w's centroid: beyond the best cost so far no cell can hold a better one.
    grid_.search(centroid(w), [&](uint32_t tri) { visit(w, tri, best); }, [&] { return best.cost; });
    return best;
  }

  // Whether a source triangle with other vertices than `best` (in the same order) also lies
  // within `reach` of w on every corner.
  bool ambiguous(const Vec w[3], const TriangleMatch& best, double reach) const {
    const std::array<uint32_t, 3> mine = vertices(best);
    bool found = false;
    grid_.search(centroid(w), [&](uint32_t tri) {
      for (int r = 0; r < 3 && !found; ++r) {
        TriangleMatch c = score(w, tri, r);
        found = c.cost <= reach && vertices(c) != mine;
      }
    }, [&] { return found ? 0.0 : reach; });
    return found;
  }

  std::array<uint32_t, 3> vertices(const TriangleMatch& m) const {
    const auto& st = source_.triangles[m.tri];
    return {st[m.rotation], st[(m.rotation + 1) % 3], st[(m.rotation + 2) % 3]};
  }

 private:
  static Vec centroid(const Vec w[3]) { return scale(add(add(w[0], w[1]), w[2]), 1.0 / 3); }
  static std::vector<Vec> centroids(const SourceGeometry& m) {
    std::vector<Vec> out(m.triangles.size());
    for (size_t i = 0; i < m.triangles.size(); ++i) {
      const Vec w[3] = {m.positions[m.triangles[i][0]], m.positions[m.triangles[i][1]], m.positions[m.triangles[i][2]]};
      out[i] = centroid(w);
    }
    return out;
  }

  TriangleMatch score(const Vec w[3], uint32_t tri, int rotation) const {
    TriangleMatch c;
    c.tri = tri;
    c.rotation = rotation;
    c.cost = c.sum = 0;
    for (int k = 0; k < 3; ++k) {
      const double d = length(sub(w[k], source_.positions[source_.triangles[tri][(k + rotation) % 3]]));
      c.cost = std::max(c.cost, d);
      c.sum += d;
    }
    return c;
  }

  void visit(const Vec w[3], uint32_t tri, TriangleMatch& best) const {
    for (int r = 0; r < 3; ++r) {
      const TriangleMatch c = score(w, tri, r);
      if (c.better_than(best)) best = c;
    }
  }

  const SourceGeometry& source_;
  std::vector<Vec> centroids_;
  PointGrid grid_;
};

void add_copies(const Triangle& t, const std::array<uint32_t, 3>& vertices, bool ambiguous, Matching& m) {
  for (int k = 0; k < 3; ++k) {
    Copy c{vertices[k], {}, ambiguous};
    std::memcpy(c.p, t.p[k], sizeof c.p);
    m.copies.push_back(c);
  }
}

// With the file's SourceTriangleIds (--keep-ids) the answer is exact: the corners of the id's
// source triangle, in the rotation that fits best (the compiler keeps the winding).
bool match_by_ids(const Scene& scene, const SourceGeometry& source, Matching& m) {
  const uint32_t* source_ids = scene.source_triangle_ids();
  if (!source_ids) return false;
  m.by_ids = true;
  for (uint32_t id = 0; id < m.corners.size(); ++id) {
    if (skipped(scene, id) || source_ids[id] >= source.triangles.size()) continue;
    const Triangle t = scene.triangle(id);
    const std::array<uint32_t, 3>& st = source.triangles[source_ids[id]];
    const Vec w[3] = {world(scene, t.p[0]), world(scene, t.p[1]), world(scene, t.p[2])};
    int rotation = 0;
    double best = INFINITY;
    for (int r = 0; r < 3; ++r) {
      double cost = 0;
      for (int k = 0; k < 3; ++k) cost += length(sub(w[k], source.positions[st[(k + r) % 3]]));
      if (cost < best) best = cost, rotation = r;
    }
    for (int k = 0; k < 3; ++k) {
      const uint32_t v = st[(k + rotation) % 3];
      m.max_distance = std::max(m.max_distance, length(sub(w[k], source.positions[v])));
      m.corners[id][k] = v;
    }
    add_copies(t, m.corners[id], false, m);
  }
  return true;
}

// How far decoding may have moved a corner of triangle `id` from its source vertex (world
// units), with a margin of two: half a step of its leaf's grid (paper), of its leaf's lattice
// (watertight) or of float (float mode) on each axis, and the float rounding of the decode.
double decode_bound(const Scene& scene, uint32_t id, const Triangle& t) {
  const SceneView& v = scene.view();
  float largest = 0;
  for (int k = 0; k < 3; ++k)
    for (int a = 0; a < 3; ++a) largest = std::max(largest, std::fabs(t.p[k][a]));
  const double ulp = std::ldexp(1.0, std::ilogb(std::max(largest, 1e-30f)) - 23);
  double step = ulp;
  if (v.quantized) {
    const uint32_t leaf = scene.leaf_of(id / 2);
    step = v.watertight ? std::ldexp(double(v.lattice->step), int(leaf_shift(v, leaf)))
                        : double(v.leaf_decode[leaf].scale);
  }
  return std::sqrt(3.0) * (step + 2 * ulp) * v.frame_to_world;
}

// Without ids: each decoded triangle to its nearest source triangle (above); the match is
// ambiguous where another source triangle also lies within the triangle's decode bound.
void match_by_geometry(const Scene& scene, const SourceGeometry& source, const Vec& lo, const Vec& hi,
                       Matching& m) {
  const TriangleMatcher matcher(source, lo, hi);
  std::vector<TriangleMatch> best(m.corners.size());
  for (uint32_t id = 0; id < m.corners.size(); ++id) {
    if (skipped(scene, id)) continue;
    const Triangle t = scene.triangle(id);
    const Vec w[3] = {world(scene, t.p[0]), world(scene, t.p[1]), world(scene, t.p[2])};
    best[id] = matcher.nearest(w);
    if (best[id].tri == kNone) continue;
    m.max_distance = std::max(m.max_distance, best[id].cost);
    m.corners[id] = matcher.vertices(best[id]);
  }
  for (uint32_t id = 0; id < m.corners.size(); ++id) {
    if (best[id].tri == kNone) continue;
    const Triangle t = scene.triangle(id);
    const Vec w[3] = {world(scene, t.p[0]), world(scene, t.p[1]), world(scene, t.p[2])};
    const bool ambiguous = matcher.ambiguous(w, best[id], decode_bound(scene, id, t));
    m.ambiguous += ambiguous;
    add_copies(t, m.corners[id], ambiguous, m);
  }
}

// Which source vertex each decoded corner is a copy of; the copies sorted and made unique (a
// copy made by any unambiguous match is not ambiguous).
Matching match_copies(const Scene& scene, const SourceGeometry& source, const Vec& lo, const Vec& hi) {
  Matching m;
  m.corners.assign(uint32_t(scene.id_count()), {kNone, kNone, kNone});
  m.copies.reserve(m.corners.size() * 3);
  if (!match_by_ids(scene, source, m)) match_by_geometry(scene, source, lo, hi, m);
  m.copy_count = m.copies.size();
  auto bits = [](const Copy& c) {
    std::array<uint32_t, 3> b;
    std::memcpy(b.data(), c.p, sizeof c.p);
    return b;
  };
  std::sort(m.copies.begin(), m.copies.end(), [&](const Copy& a, const Copy& b) {
    if (a.vertex != b.vertex) return a.vertex < b.vertex;
    if (bits(a) != bits(b)) return bits(a) < bits(b);
    return a.ambiguous < b.ambiguous;  // the unambiguous one first: unique keeps it
  });
  m.copies.erase(std::unique(m.copies.begin(), m.copies.end(),
                             [](const Copy& a, const Copy& b) { return a.vertex == b.vertex && same_bits(a.p, b.p); }),
                 m.copies.end());
  return m;
}

// Groups the distinct copies by source vertex: gaps and the largest one, between copies that
// unambiguous matches made. Also returns, per source vertex, the index of its first distinct
// copy (kNone if it has none).
std::vector<uint32_t> measure_gaps(const Scene& scene, const Matching& m, const Topology& topo, CrackReport& r) {
  std::vector<uint32_t> first_copy(topo.uses.size(), kNone);
  for (uint32_t v = 0; v < topo.uses.size(); ++v) r.shared_vertices += topo.uses[v] >= 2;
  for (size_t i = 0; i < m.copies.size();) {
    size_t j = i;
    std::vector<size_t> sure;
    for (; j < m.copies.size() && m.copies[j].vertex == m.copies[i].vertex; ++j)
      if (!m.copies[j].ambiguous) sure.push_back(j);
    const uint32_t v = m.copies[i].vertex;
    first_copy[v] = uint32_t(i);
    if (sure.size() > 1 && topo.uses[v] >= 2) {
      ++r.gaps;
      for (size_t a = 0; a < sure.size(); ++a)
        for (size_t b = a + 1; b < sure.size(); ++b)
          r.max_gap = std::max(r.max_gap, length(sub(world(scene, m.copies[sure[a]].p), world(scene, m.copies[sure[b]].p))));
    }
    i = j;
  }
  return first_copy;
}

// --- Leaking rays ------------------------------------------------------------------------------
//
// The rule: a ray aimed at a point ON the decoded surface must hit the surface at or before
// that point, closed mesh or not, wherever it starts. With dir = target - org the target is at
// t = 1, so a ray leaks when it misses, or when its closest hit is at t > 1 + slack.
//
// The slack is 1e-4 plus what float rounding alone can move the hit. The ray's t = 1 point
// (org + dir, exactly) misses the exact target by the rounding of the target (an edge point)
// and of dir: that miss is computed per ray. The intersection test works on coordinates
// relative to the origin, so its own rounding is a few float steps of |dir| plus the triangle's
// size. Along a ray that meets the surface's planes at a cosine c, a distance d is worth
// d / (|dir| c) in t. Without this, a scene far from the origin "leaks" in float mode.
//
// Only rays that cross the surface at the target are shot: every incident triangle seen from
// the same side, none within kMinCosine of grazing, and the miss small enough that the ray
// crosses those triangles and no others. A ray that merely touches the surface there (a
// silhouette seen along it) can pass beside it by rounding alone, and near grazing rounding is
// worth arbitrarily much t; neither says anything about the file.
//
// Targets are interior edges (two triangles) and interior vertices (every edge interior):
// a ray aimed at a point of the mesh's boundary may pass beside it by rounding, crack or not.

constexpr int kFarRaysPerTarget = 6, kNearRaysPerTarget = 2;  // near: one on each side
constexpr double kMinCosine = 0.05;
constexpr double kSlack = 1e-4;
constexpr double kNearOffset = 1e-3;  // of the diagonal
constexpr size_t kMaxExamples = 10;

struct Target {
  Vec exact;          // on a decoded triangle, in double
  float p[3];         // the float point rays are aimed at, in the file's local space
  Vec normal;         // mean of the incident triangles' normals
  std::vector<Vec> planes;  // their unit normals, for the crossing test and the slack
  double reach = 0;         // a ray crossing the planes nearer the target crosses these triangles
  // Edge targets: the edge's direction and, per incident triangle, the unit direction from the
  // edge into it, perpendicular to the edge (the triangle's half-plane around the edge).
  bool edge = false;
  Vec edge_dir{};
  Vec side[2]{};
  // The same around the target in the SOURCE mesh, in double: a ray is shot only where it
  // crosses the source surface properly too (see proper_source_* below). source_spokes: vertex
  // targets, per incident triangle, its two other corners minus the vertex, in winding order.
  std::vector<Vec> source_planes;
  Vec source_edge_dir{};
  Vec source_side[2]{};
  std::vector<std::array<Vec, 2>> source_spokes;
  uint64_t stream = 0;      // which random stream its rays draw from
};

class LeakTester {
 public:
  LeakTester(const Scene& scene, const Vec& lo, const Vec& hi, CrackReport& r) : scene_(scene), r_(r) {
    centre_ = scale(add(lo, hi), 0.5);
    diag_ = length(sub(hi, lo));
    radius_ = 0.55 * diag_ + 1e-6 * std::max(1.0, length(centre_));  // outside the bounding sphere
  }

  // Shoots up to `budget` rays at t. Each target draws from its own stream, so its rays do not
  // depend on which rays other targets could shoot: a float and a paper file of one mesh get
  // the same targets and the same directions.
  void shoot_at(const Target& t, uint64_t seed, uint64_t budget) {
    Random rng{seed ^ (0xD1B54A32D192ED03ull * (t.stream + 1))};
    uint64_t shot = 0;
    for (int i = 0; i < kFarRaysPerTarget && shot < budget; ++i)
      for (int attempt = 0; attempt < 8; ++attempt)  // redraw a direction that would not cross squarely
        if (shoot(t, add(centre_, scale(rng.unit_vector(), radius_)))) {
          ++shot;
          break;
        }
    const double offset = kNearOffset * diag_;
    for (int side = 0; side < kNearRaysPerTarget && shot < budget; ++side)
      if (length(t.normal) > 0 && shoot(t, add(t.exact, scale(t.normal, side == 0 ? offset : -offset)))) ++shot;
  }

 private:
  // How squarely the ray crosses the surface at the target: the smallest |cosine| between it
  // and the incident triangles' planes, or 0 when it meets them from different sides (then the
  // target is on a silhouette seen along the ray, which the ray only touches: rounding may let
  // it pass beside the surface however closed the surface is).
  static double crossing_cosine(const std::vector<Vec>& planes, const Vec& dir, double dir_len) {
    double cosine = 1;
    int sides = 0;  // bit 0: some plane faces the ray, bit 1: some plane faces away
    for (const Vec& n : planes) {
      const double c = dot(dir, n) / dir_len;
      sides |= c < 0 ? 1 : 2;
      cosine = std::min(cosine, std::abs(c));
    }
    return sides == 3 || planes.empty() ? 0 : cosine;
  }

  // An edge's two triangles close the surface along the ray only when, seen along the edge,
  // their half-planes lie on opposite sides of the ray. Where both lie on one side (a fin, two
  // coincident triangles, a triangle folded back onto its neighbour) the edge is a boundary of
  // what the surface covers, and rounding may pass the ray beside it in any file.
  static bool crosses_between_sides(const Vec& edge_dir, const Vec side[2], const Vec& dir) {
    const Vec across = sub(dir, scale(edge_dir, dot(dir, edge_dir)));  // dir seen along the edge
    const double len = length(across);
    if (!(len > 0)) return false;
    const double s0 = dot(edge_dir, cross(across, side[0])) / len;
    const double s1 = dot(edge_dir, cross(across, side[1])) / len;
    return s0 * s1 < 0 && std::min(std::fabs(s0), std::fabs(s1)) >= kMinCosine;
  }

  // Seen along the ray, the incident source triangles wind around a vertex target exactly
  // once: the ray pierces the surface there. A corner of a lone or doubled face (its triangles
  // cover less than a full turn) or a fan that folds over itself (more) is only touched.
  static bool winds_once(const std::vector<std::array<Vec, 2>>& spokes, const Vec& dir, double dir_len) {
    const Vec d = scale(dir, 1 / dir_len);
    double turn = 0;
    for (const auto& s : spokes) {
      const Vec a = sub(s[0], scale(d, dot(s[0], d))), b = sub(s[1], scale(d, dot(s[1], d)));
      turn += std::atan2(dot(d, cross(a, b)), dot(a, b));
    }
    return std::fabs(std::fabs(turn) - 2 * kPi) < 1e-6;
  }

  // The ray crosses the SOURCE surface properly at the target: what the file's triangles may
  // only approximate. Where the source itself is only touched there, no file can be blamed.
  static bool crosses_source(const Target& t, const Vec& dir, double dir_len) {
    if (crossing_cosine(t.source_planes, dir, dir_len) < kMinCosine) return false;
    return t.edge ? crosses_between_sides(t.source_edge_dir, t.source_side, dir) : winds_once(t.source_spokes, dir, dir_len);
  }

  // False when the ray would not cross the surface squarely at the target and was not shot.
  // The ray is built and traced in the file's local space (world space unless the file has a
  // scene frame), where the decoded target is exact: a float world ray could not even aim at a
  // small part far from the origin. t = 1 at the target in either space.
  bool shoot(const Target& t, const Vec& world_origin) {
    const SceneView& v = scene_.view();
    const Vec origin = to_local(v, world_origin), exact = to_local(v, t.exact);
    Ray ray{};
    for (int a = 0; a < 3; ++a) {
      ray.org[a] = float(origin[a]);
      ray.dir[a] = t.p[a] - ray.org[a];
    }
    ray.tmin = 0;
    ray.tmax = std::numeric_limits<float>::infinity();
    const Vec dir = to_vec(ray.dir);
    const double dir_len = length(dir);
    if (!(dir_len > 0)) return false;
    const double cosine = crossing_cosine(t.planes, dir, dir_len);
    if (cosine < kMinCosine) return false;
    if (t.edge && !crosses_between_sides(t.edge_dir, t.side, dir)) return false;
    if (!crosses_source(t, dir, dir_len)) return false;

    // Where the ray crosses the planes is within miss / cosine of the target; beyond reach it
    // could cross other triangles, seen from any side.
    const double rounding = 16 * 0x1p-24 * (dir_len + diag_ * v.frame_to_local);  // the intersection test's own
    const double miss = length(sub(add(to_vec(ray.org), dir), exact)) + rounding;
    if (miss / cosine > 0.5 * t.reach * v.frame_to_local) return false;
    const double slack = kSlack + miss / (dir_len * cosine);
    const Hit hit = trace_local(v, ray, false);
    ++r_.rays_tested;
    if (hit.prim != kInvalidId && double(hit.t) <= 1 + slack) return true;
    ++r_.leaks;
    if (r_.leak_examples.size() < kMaxExamples) {
      LeakExample e{};  // in world space
      const Vec org = world(scene_, ray.org);
      for (int a = 0; a < 3; ++a) {
        e.org[a] = float(org[a]);
        e.dir[a] = float(double(ray.dir[a]) * v.frame_to_world);
        e.target[a] = float(t.exact[a]);
      }
      e.t = hit.t;
      e.prim = hit.prim;
      r_.leak_examples.push_back(e);
    }
    return true;
  }

  const Scene& scene_;
  CrackReport& r_;
  Vec centre_{};
  double diag_ = 0, radius_ = 0;
};

// Source triangle -> the file's triangle with the same three source vertices. The rays meet
// the decoded triangles, whose planes may differ from the source's by far more than rounding
// (a float file far from the origin, a coarse paper leaf), so the crossing test uses theirs.
class DecodedTriangles {
 public:
  DecodedTriangles(const Scene& scene, const Matching& m) : scene_(scene), corners_(&m.corners) {
    for (uint32_t id = 0; id < m.corners.size(); ++id)
      if (m.corners[id][0] != kNone) by_corners_.emplace_back(sorted(m.corners[id]), id);
    std::sort(by_corners_.begin(), by_corners_.end());  // equal corners: the lowest id first
  }

  // The corners of source triangle `tri` as the file decodes them; false when no triangle of
  // the file was matched to it (the compiler dropped it, or matching mistook a vertex).
  // They come in the source triangle's own order, so that its winding (its normal's side) is
  // its own even when a triangle with the same corners and the other winding was matched.
  bool corners(const SourceGeometry& source, uint32_t tri, std::array<Vec, 3>& out) const {
    const std::array<uint32_t, 3> key = sorted(source.triangles[tri]);
    const auto it = std::lower_bound(by_corners_.begin(), by_corners_.end(), std::make_pair(key, 0u));
    if (it == by_corners_.end() || it->first != key) return false;
    const Triangle t = scene_.triangle(it->second);
    const std::array<uint32_t, 3>& decoded_corners = (*corners_)[it->second];
    for (int j = 0; j < 3; ++j) {
      int k = 0;
      while (k < 2 && decoded_corners[k] != source.triangles[tri][j]) ++k;
      out[j] = world(scene_, t.p[k]);
    }
    return true;
  }

 private:
  static std::array<uint32_t, 3> sorted(std::array<uint32_t, 3> c) {
    std::sort(c.begin(), c.end());
    return c;
  }

  const Scene& scene_;
  const std::vector<std::array<uint32_t, 3>>* corners_;  // per decoded id: source vertices (Matching)
  std::vector<std::pair<std::array<uint32_t, 3>, uint32_t>> by_corners_;
};

double distance_to_line(const Vec& p, const Vec& a, const Vec& b) {
  const Vec ab = sub(b, a);
  const double len = length(ab);
  return len > 0 ? length(cross(sub(p, a), ab)) / len : length(sub(p, a));
}

// The planes of the given source triangles as decoded (degenerate ones left out: they cover
// nothing), their mean normal, and how far the target is from the edges that do not hold it:
// a ray that crosses the planes nearer than that crosses these triangles. False when the
// decoded surface around the target is not known: then no ray is aimed at it.
bool set_planes(const SourceGeometry& source, const DecodedTriangles& decoded, const uint32_t* tris,
                size_t count, bool on_edge, Target& t) {
  Vec sum{0, 0, 0};
  t.reach = std::numeric_limits<double>::infinity();
  for (size_t i = 0; i < count; ++i) {
    std::array<Vec, 3> c;
    if (!decoded.corners(source, tris[i], c)) {
      const auto& v = source.triangles[tris[i]];
      const Vec n = unit_normal(source.positions[v[0]], source.positions[v[1]], source.positions[v[2]]);
      if (length(n) == 0) continue;  // degenerate at the source too: dropped, covers nothing
      return false;
    }
    const Vec n = unit_normal(c[0], c[1], c[2]);
    if (length(n) == 0) continue;
    t.planes.push_back(n);
    sum = add(sum, n);
    double d[3];
    for (int k = 0; k < 3; ++k) d[k] = distance_to_line(t.exact, c[k], c[(k + 1) % 3]);
    std::sort(d, d + 3);
    t.reach = std::min(t.reach, on_edge ? d[1] : d[2]);  // an edge target lies on one, a vertex on two
  }
  const double len = length(sum);
  t.normal = len > 0 ? scale(sum, 1 / len) : Vec{0, 0, 0};
  return !t.planes.empty();
}

// Target::side for the edge (a, b) of the two triangles `tris`; false if a side is degenerate.
bool set_edge_sides(const SourceGeometry& source, const DecodedTriangles& decoded, const uint32_t* tris,
                    const Vec& a, const Vec& b, Target& t) {
  const Vec e = sub(b, a);
  const double el = length(e);
  if (!(el > 0)) return false;
  t.edge_dir = scale(e, 1 / el);
  for (int i = 0; i < 2; ++i) {
    std::array<Vec, 3> c;
    if (!decoded.corners(source, tris[i], c)) return false;
    int far = 0;  // the corner off the edge
    for (int k = 1; k < 3; ++k)
      if (distance_to_line(c[k], a, b) > distance_to_line(c[far], a, b)) far = k;
    Vec p = sub(c[far], a);
    p = sub(p, scale(t.edge_dir, dot(p, t.edge_dir)));
    const double pl = length(p);
    if (!(pl > 0)) return false;
    t.side[i] = scale(p, 1 / pl);
  }
  t.edge = true;
  return true;
}

// --- Where the source surface is proper -------------------------------------------------------
//
// Messy sources carry faces that cover nothing or cover a point twice: a face that repeats its
// vertex cycle, a quad beside its own two triangles, the same triangle twice, slivers. Their
// edges and corners can look interior to the topology (each edge has two triangles) while a ray
// aimed there only touches a corner, or aims at a point no proper face covers; such a ray may
// pass beside the surface in any file, crack or not. Targets are kept only where the source's
// incident triangles are proper (not degenerate, no two on the same vertices) and, per ray,
// where the ray crosses the source surface there (LeakTester::crosses_source).

constexpr double kMinAltitude = 1e-6;  // of the triangle's longest edge: below it, a sliver

bool proper_triangle(const SourceGeometry& source, uint32_t tri) {
  const auto& v = source.triangles[tri];
  const Vec& a = source.positions[v[0]];
  const Vec& b = source.positions[v[1]];
  const Vec& c = source.positions[v[2]];
  const double longest = std::max({length(sub(b, a)), length(sub(c, b)), length(sub(a, c))});
  const double area2 = length(cross(sub(b, a), sub(c, a)));
  return longest > 0 && area2 / longest >= kMinAltitude * longest;  // smallest altitude = area2 / longest
}

std::array<uint32_t, 3> sorted_corners(std::array<uint32_t, 3> c) {
  std::sort(c.begin(), c.end());
  return c;
}

// The triangles are all proper and no two have the same vertices.
bool proper_triangles(const SourceGeometry& source, const uint32_t* tris, size_t count) {
  for (size_t i = 0; i < count; ++i) {
    if (!proper_triangle(source, tris[i])) return false;
    for (size_t j = 0; j < i; ++j)
      if (sorted_corners(source.triangles[tris[i]]) == sorted_corners(source.triangles[tris[j]])) return false;
  }
  return true;
}

void set_source_planes(const SourceGeometry& source, const uint32_t* tris, size_t count, Target& t) {
  for (size_t i = 0; i < count; ++i) {
    const auto& v = source.triangles[tris[i]];
    t.source_planes.push_back(unit_normal(source.positions[v[0]], source.positions[v[1]], source.positions[v[2]]));
  }
}

// An edge target's source geometry; false where the source is not proper there.
bool set_source_edge(const SourceGeometry& source, const Edge& e, Target& t) {
  if (!proper_triangles(source, e.tri, 2)) return false;
  set_source_planes(source, e.tri, 2, t);
  const Vec& a = source.positions[e.a];
  const Vec& b = source.positions[e.b];
  t.source_edge_dir = scale(sub(b, a), 1 / length(sub(b, a)));
  for (int i = 0; i < 2; ++i) {
    uint32_t far = kNone;
    for (uint32_t v : source.triangles[e.tri[i]])
      if (v != e.a && v != e.b) far = v;
    if (far == kNone) return false;
    Vec p = sub(source.positions[far], a);
    p = sub(p, scale(t.source_edge_dir, dot(p, t.source_edge_dir)));
    t.source_side[i] = scale(p, 1 / length(p));  // > 0: the triangle is proper
  }
  return true;
}

// A vertex target's source geometry; false where the source is not proper there.
bool set_source_vertex(const SourceGeometry& source, uint32_t vertex, const uint32_t* tris, size_t count,
                       Target& t) {
  if (!proper_triangles(source, tris, count)) return false;
  set_source_planes(source, tris, count, t);
  const Vec& p = source.positions[vertex];
  for (size_t i = 0; i < count; ++i) {
    const auto& v = source.triangles[tris[i]];
    int k = 0;
    while (k < 2 && v[k] != vertex) ++k;
    t.source_spokes.push_back({sub(source.positions[v[(k + 1) % 3]], p), sub(source.positions[v[(k + 2) % 3]], p)});
  }
  return true;
}

void set_point(const Scene& scene, const Vec& exact, Target& t) {
  t.exact = exact;
  const Vec local = to_local(scene.view(), exact);
  for (int a = 0; a < 3; ++a) t.p[a] = float(local[a]);
}

// Edge targets: a point at s = 0.5 or a random s between the decoded copies of the edge's
// endpoints, both taken from ONE decoded triangle that holds the edge (the first by id).
std::vector<Target> edge_targets(const Scene& scene, const SourceGeometry& source, const Topology& topo,
                                 const Matching& m, const DecodedTriangles& decoded, Random& rng, size_t count) {
  if (topo.interior_edges.empty()) return {};
  struct Pick {
    uint32_t edge;
    double s;
    uint32_t id = kNone;
    int ka = 0, kb = 0;
  };
  std::vector<Pick> picks(count);
  std::unordered_map<uint64_t, std::vector<uint32_t>> wanted;  // edge key -> picks
  for (size_t i = 0; i < count; ++i) {
    picks[i].edge = uint32_t(rng.below(topo.interior_edges.size()));
    picks[i].s = (i % 2 == 0) ? 0.5 : rng.uniform();
    const Edge& e = topo.interior_edges[picks[i].edge];
    wanted[uint64_t(e.a) << 32 | e.b].push_back(uint32_t(i));
  }
  for (uint32_t id = 0; id < m.corners.size() && !wanted.empty(); ++id) {
    const auto& c = m.corners[id];
    if (c[0] == kNone) continue;
    for (int k = 0; k < 3; ++k) {
      const int ka = k, kb = (k + 1) % 3;
      if (c[ka] == c[kb]) continue;
      const uint64_t key = uint64_t(std::min(c[ka], c[kb])) << 32 | std::max(c[ka], c[kb]);
      const auto it = wanted.find(key);
      if (it == wanted.end()) continue;
      for (uint32_t p : it->second) {
        picks[p].id = id;
        picks[p].ka = c[ka] < c[kb] ? ka : kb;  // the copy of the lower-numbered endpoint
        picks[p].kb = c[ka] < c[kb] ? kb : ka;
      }
      wanted.erase(it);
    }
  }
  std::vector<Target> targets;
  for (const Pick& p : picks) {
    if (p.id == kNone) continue;  // no decoded triangle holds it (dropped as degenerate)
    const Triangle tri = scene.triangle(p.id);
    const Vec a = world(scene, tri.p[p.ka]), b = world(scene, tri.p[p.kb]);
    Target t;
    t.stream = 2 * uint64_t(&p - picks.data());
    set_point(scene, add(a, scale(sub(b, a), p.s)), t);
    if (set_planes(source, decoded, topo.interior_edges[p.edge].tri, 2, true, t) &&
        set_edge_sides(source, decoded, topo.interior_edges[p.edge].tri, a, b, t) &&
        set_source_edge(source, topo.interior_edges[p.edge], t))
      targets.push_back(std::move(t));
  }
  return targets;
}

// Vertex targets: one decoded copy (the first by bits) of an interior source vertex.
std::vector<Target> vertex_targets(const Scene& scene, const SourceGeometry& source, const Topology& topo, const Matching& m,
                                   const DecodedTriangles& decoded, const std::vector<uint32_t>& first_copy,
                                   Random& rng, size_t count) {
  std::vector<Target> targets;
  if (topo.interior_vertices.empty()) return targets;
  for (size_t i = 0; i < count; ++i) {
    const uint32_t v = topo.interior_vertices[rng.below(topo.interior_vertices.size())];
    if (first_copy[v] == kNone) continue;
    Target t;
    t.stream = 2 * i + 1;
    set_point(scene, world(scene, m.copies[first_copy[v]].p), t);
    const uint32_t* fan = topo.fan.data() + topo.fan_begin[v];
    const size_t fan_size = topo.fan_begin[v + 1] - topo.fan_begin[v];
    if (set_planes(source, decoded, fan, fan_size, false, t) && set_source_vertex(source, v, fan, fan_size, t))
      targets.push_back(std::move(t));
  }
  return targets;
}

void measure_leaks(const Scene& scene, const SourceGeometry& source, const Topology& topo, const Matching& m,
                   const std::vector<uint32_t>& first_copy, const Vec& lo, const Vec& hi, const CrackOptions& options,
                   CrackReport& r) {
  if (options.leak_rays == 0) return;
  Random rng{options.seed};
  // Half the targets edges, half vertices; spare targets for those the file holds no known
  // copy of, or whose rays would not cross the surface squarely.
  const uint64_t per_target = kFarRaysPerTarget + kNearRaysPerTarget;
  const size_t wanted = size_t(options.leak_rays / per_target + 1);
  const size_t spare = wanted / 2 + 16;
  const bool both = !topo.interior_edges.empty() && !topo.interior_vertices.empty();
  const size_t per_kind = both ? (wanted + spare) / 2 + 1 : wanted + spare;
  const DecodedTriangles decoded(scene, m);
  const std::vector<Target> edges = edge_targets(scene, source, topo, m, decoded, rng, per_kind);
  const std::vector<Target> vertices = vertex_targets(scene, source, topo, m, decoded, first_copy, rng, per_kind);
  LeakTester tester(scene, lo, hi, r);
  // Alternate edge and vertex targets until the budget is spent.
  for (size_t i = 0; r.rays_tested < options.leak_rays && (i < edges.size() || i < vertices.size()); ++i) {
    if (i < edges.size()) tester.shoot_at(edges[i], options.seed, options.leak_rays - r.rays_tested);
    if (i < vertices.size() && r.rays_tested < options.leak_rays)
      tester.shoot_at(vertices[i], options.seed, options.leak_rays - r.rays_tested);
  }
}

nlohmann::json vec_json(const float p[3]) { return {p[0], p[1], p[2]}; }

}  // namespace

nlohmann::json CrackReport::to_json() const {
  nlohmann::json examples = nlohmann::json::array();
  for (const LeakExample& e : leak_examples)
    examples.push_back({{"org", vec_json(e.org)},
                        {"dir", vec_json(e.dir)},
                        {"target", vec_json(e.target)},
                        {"t", std::isfinite(e.t) ? nlohmann::json(e.t) : nlohmann::json(nullptr)},  // null: a miss
                        {"prim", e.prim == kInvalidId ? nlohmann::json(nullptr) : nlohmann::json(e.prim)}});
  return {{"matching", matching},
          {"ambiguous_matches", ambiguous_matches},
          {"scene_diagonal", scene_diagonal},
          {"decoded_copies", decoded_copies},
          {"max_match_distance", max_match_distance},
          {"shared_vertices", shared_vertices},
          {"gaps", gaps},
          {"max_gap", max_gap},
          {"max_gap_relative", max_gap_relative},
          {"interior_edges", interior_edges},
          {"interior_vertices", interior_vertices},
          {"rays_tested", rays_tested},
          {"leaks", leaks},
          {"leak_rule", "a ray that crosses the decoded surface at a point of an interior edge or vertex misses, "
                        "or first hits beyond that point (t > 1 + 1e-4 + float rounding)"},
          {"leak_examples", examples}};
}

CrackReport measure_cracks(const Scene& scene, const SourceGeometry& source, const CrackOptions& options) {
  CrackReport r;
  if (source.positions.empty()) return r;
  Vec lo = source.positions.front(), hi = lo;
  for (const Vec& p : source.positions)
    for (int a = 0; a < 3; ++a) lo[a] = std::min(lo[a], p[a]), hi[a] = std::max(hi[a], p[a]);
  r.scene_diagonal = length(sub(hi, lo));

  const Topology topo = source_topology(source);
  r.interior_edges = topo.interior_edges.size();
  r.interior_vertices = topo.interior_vertices.size();
  const Matching m = match_copies(scene, source, lo, hi);
  r.decoded_copies = m.copy_count;
  r.ambiguous_matches = m.ambiguous;
  r.matching = m.by_ids ? "source triangle ids" : "nearest source triangle";
  r.max_match_distance = m.max_distance;

  const std::vector<uint32_t> first_copy = measure_gaps(scene, m, topo, r);
  r.max_gap_relative = r.scene_diagonal > 0 ? r.max_gap / r.scene_diagonal : 0;
  measure_leaks(scene, source, topo, m, first_copy, lo, hi, options, r);
  return r;
}

}  // namespace qbvh16::validate
