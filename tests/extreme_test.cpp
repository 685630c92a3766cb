// extreme_test.cpp - stiff and extreme geometry and rays, against a double-precision reference.
//
// Each case is a mesh built here (extreme coordinates, slivers, degenerate and non-manifold
// faces, flat or tiny scenes). It is compiled in every mode, must validate, must trace exactly
// like brute force over its own decoded triangles, and must meet the accuracy bound of
// spec/qbvh16.md §8.8 (accuracy) against the SOURCE triangles, computed in double:
//
//   a hit point o + t*d lies within  e_tri + 2^-20 * (t*|d| + D + F)  of its source triangle,
//
// where e_tri is the decode error of that triangle's corners (decoded against source, in
// world units), D the scene diagonal and F = |o - frame origin| for a framed file (0 if not).
// Where the double reference (the same float ray against the source triangles) crosses a
// triangle squarely and well inside it, the file's hit is no later than that crossing allows:
// t*|d| <= t_ref*|d| + bound / cos, and the ray does not miss. A framed file is traced also with
// the rays given in its local space, as an application would that keeps its rays there.
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <limits>
#include <random>
#include <string>

#include "qbvh16/detail/traverse.h"
#include "test_util.h"
#include "validate.h"
#include "writer.h"

namespace qbvh16::test {
namespace {

using compiler::Mode;
using compiler::SourceMesh;
using V3 = std::array<double, 3>;

V3 sub(const V3& a, const V3& b) { return {a[0] - b[0], a[1] - b[1], a[2] - b[2]}; }
V3 add(const V3& a, const V3& b) { return {a[0] + b[0], a[1] + b[1], a[2] + b[2]}; }
V3 mul(const V3& a, double s) { return {a[0] * s, a[1] * s, a[2] * s}; }
double dot(const V3& a, const V3& b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
V3 cross(const V3& a, const V3& b) {
  return {a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]};
}
double norm(const V3& a) { return std::sqrt(dot(a, a)); }

// Distance from p to triangle (a, b, c), in double (Ericson's closest point, any shape: a
// degenerate triangle falls back to its edges).
double distance_to_triangle(const V3& p, const V3& a, const V3& b, const V3& c) {
  auto seg = [&](const V3& x, const V3& y) {
    const V3 e = sub(y, x);
    const double l = dot(e, e);
    const double s = l > 0 ? std::clamp(dot(sub(p, x), e) / l, 0.0, 1.0) : 0.0;
    return norm(sub(p, add(x, mul(e, s))));
  };
  double best = std::min({seg(a, b), seg(b, c), seg(c, a)});
  const V3 n = cross(sub(b, a), sub(c, a));
  const double nn = dot(n, n);
  if (nn > 0) {
    const double d = dot(sub(p, a), n) / nn;
    const V3 q = sub(p, mul(n, d));  // p projected onto the plane
    const bool inside = dot(cross(sub(b, a), sub(q, a)), n) >= 0 && dot(cross(sub(c, b), sub(q, b)), n) >= 0 &&
                        dot(cross(sub(a, c), sub(q, c)), n) >= 0;
    if (inside) best = std::min(best, std::fabs(d) * std::sqrt(nn));
  }
  return best;
}

constexpr uint32_t kNone = 0xFFFFFFFFu;

// The first source triangle the ray (o, d) crosses, in double (Moller-Trumbore, two-sided,
// t >= 0), with how squarely (|cosine|) and how far inside (distance to its nearest edge).
struct Reference {
  double t = INFINITY;
  uint32_t tri = kNone;
  double cosine = 0, margin = 0;
};

Reference reference_hit(const SourceMesh& m, const V3& o, const V3& d) {
  Reference r;
  for (uint32_t i = 0; i < m.triangles.size(); ++i) {
    const auto& tr = m.triangles[i];
    const V3 &a = m.positions[tr[0]], &b = m.positions[tr[1]], &c = m.positions[tr[2]];
    const V3 e1 = sub(b, a), e2 = sub(c, a), pv = cross(d, e2);
    const double det = dot(e1, pv);
    if (det == 0) continue;
    const V3 tv = sub(o, a);
    const double u = dot(tv, pv) / det;
    if (u < 0 || u > 1) continue;
    const V3 qv = cross(tv, e1);
    const double w = dot(d, qv) / det;
    if (w < 0 || u + w > 1) continue;
    const double t = dot(e2, qv) / det;
    if (t < 0 || t >= r.t) continue;
    r.t = t;
    r.tri = i;
    const V3 n = cross(e1, e2);
    r.cosine = std::fabs(dot(n, d)) / (norm(n) * norm(d));
    const double twice_area = norm(n);
    const double bary[3] = {1 - u - w, u, w};
    const double edge[3] = {norm(sub(c, b)), norm(sub(a, c)), norm(e1)};  // opposite each corner
    r.margin = INFINITY;
    for (int k = 0; k < 3; ++k) r.margin = std::min(r.margin, bary[k] * twice_area / edge[k]);
  }
  return r;
}

double diagonal(const SourceMesh& m) {
  V3 lo{INFINITY, INFINITY, INFINITY}, hi{-INFINITY, -INFINITY, -INFINITY};
  for (const V3& p : m.positions)
    for (int a = 0; a < 3; ++a) lo[a] = std::min(lo[a], p[a]), hi[a] = std::max(hi[a], p[a]);
  return norm(sub(hi, lo));
}

SourceMesh transformed(SourceMesh m, double scale, const V3& offset) {
  for (V3& p : m.positions) p = add(mul(p, scale), offset);
  return m;
}

// Two meshes as one (materials kept apart).
SourceMesh merged(const SourceMesh& a, const SourceMesh& b) {
  SourceMesh m = a;
  const uint32_t base = uint32_t(a.positions.size());
  m.positions.insert(m.positions.end(), b.positions.begin(), b.positions.end());
  for (auto t : b.triangles) m.triangles.push_back({t[0] + base, t[1] + base, t[2] + base});
  m.triangle_material.insert(m.triangle_material.end(), b.triangle_material.begin(), b.triangle_material.end());
  return m;
}

SourceMesh mesh_of(std::vector<V3> positions, std::vector<std::array<uint32_t, 3>> triangles) {
  SourceMesh m;
  m.positions = std::move(positions);
  m.triangles = std::move(triangles);
  m.triangle_material.assign(m.triangles.size(), 0);
  return m;
}

// An n x n grid of quads in the z = 0 plane (a flat scene), each split into two triangles.
SourceMesh flat_grid(int n) {
  std::vector<V3> p;
  std::vector<std::array<uint32_t, 3>> t;
  for (int y = 0; y <= n; ++y)
    for (int x = 0; x <= n; ++x) p.push_back({double(x) / n, double(y) / n, 0.0});
  for (int y = 0; y < n; ++y)
    for (int x = 0; x < n; ++x) {
      const uint32_t a = y * (n + 1) + x, b = a + 1, c = a + n + 1, d = c + 1;
      t.push_back({a, b, d});
      t.push_back({a, d, c});
    }
  return mesh_of(p, t);
}

// Rays through random points inside random non-degenerate source triangles, from a sphere
// around the scene, with unit directions (computed in double, then rounded).
struct AimedRay {
  Ray ray;
  V3 origin;      // the ray's origin in double, before rounding
  uint32_t tri;   // the source triangle aimed at
  double t_aim;   // where the float ray passes the aimed point, in double
};

std::vector<AimedRay> aimed_rays(const SourceMesh& m, size_t count, uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u01(0, 1);
  V3 lo{INFINITY, INFINITY, INFINITY}, hi{-INFINITY, -INFINITY, -INFINITY};
  for (const V3& p : m.positions)
    for (int a = 0; a < 3; ++a) lo[a] = std::min(lo[a], p[a]), hi[a] = std::max(hi[a], p[a]);
  const V3 centre = mul(add(lo, hi), 0.5);
  const double radius = 0.75 * norm(sub(hi, lo));
  std::vector<uint32_t> usable;
  for (uint32_t i = 0; i < m.triangles.size(); ++i) {
    const auto& t = m.triangles[i];
    if (norm(cross(sub(m.positions[t[1]], m.positions[t[0]]), sub(m.positions[t[2]], m.positions[t[0]]))) > 0)
      usable.push_back(i);
  }
  std::vector<AimedRay> out;
  for (size_t k = 0; k < count && !usable.empty(); ++k) {
    const uint32_t tri = usable[rng() % usable.size()];
    const auto& t = m.triangles[tri];
    // Barycentrics of at least 0.2 / 2.2 each: well inside, away from every edge.
    double w[3], sum = 0;
    for (double& x : w) sum += x = 0.2 + u01(rng);
    const V3 target = add(add(mul(m.positions[t[0]], w[0] / sum), mul(m.positions[t[1]], w[1] / sum)),
                          mul(m.positions[t[2]], w[2] / sum));
    V3 dir{u01(rng) - 0.5, u01(rng) - 0.5, u01(rng) - 0.5};
    dir = mul(dir, 1 / norm(dir));
    const V3 origin = add(centre, mul(dir, radius));
    const V3 d = sub(target, origin);
    const V3 unit = mul(d, 1 / norm(d));
    AimedRay a;
    a.ray = Ray{{float(origin[0]), float(origin[1]), float(origin[2])}, 0.0f,
                {float(unit[0]), float(unit[1]), float(unit[2])}, kInfinity};
    const V3 o{a.ray.org[0], a.ray.org[1], a.ray.org[2]}, fd{a.ray.dir[0], a.ray.dir[1], a.ray.dir[2]};
    a.t_aim = dot(sub(target, o), fd) / dot(fd, fd);
    a.origin = origin;
    a.tri = tri;
    out.push_back(a);
  }
  return out;
}

struct ModeCase {
  Mode mode;
  uint32_t leaf_size;
};
const ModeCase kModes[] = {{Mode::Paper, 16}, {Mode::Watertight, 16}, {Mode::Float, 4}, {Mode::Paper, 1}};

// Compiles `m` in every mode and checks validity, brute-force agreement and the accuracy bound.
// Returns the hits of the first mode, for cases that assert more.
// min_checked: the fraction of rays that must cross the source squarely well inside a triangle
// (and so be checked for lateness and misses); low for scenes of slivers, which quantization
// may collapse.
void check_case(const std::string& name, const SourceMesh& m, size_t ray_count = 300, double min_checked = 0.25) {
  const double diag = diagonal(m);
  const std::vector<AimedRay> rays = aimed_rays(m, ray_count, 1234);
  for (const ModeCase& mc : kModes) {
    SCOPED_TRACE(name + " / " + compiler::mode_name(mc.mode) + " leaf " + std::to_string(mc.leaf_size));
    compiler::CompileOptions o;
    o.mode = mc.mode;
    o.leaf_size = mc.leaf_size;
    o.keep_ids = true;
    o.threads = 2;
    compiler::CompileStats stats;
    std::vector<uint8_t> bytes;
    ASSERT_NO_THROW(bytes = compiler::compile_mesh(m, o, &stats));
    const validate::Report report = validate::validate_bytes(bytes.data(), bytes.size(), name);
    EXPECT_TRUE(report.valid()) << (report.failures.empty() ? "" : report.failures[0]);
    const Scene scene = Scene::from_bytes(bytes.data(), bytes.size(), name);
    const SceneView& v = scene.view();
    if (mc.mode == Mode::Watertight) {
      // Watertight stays closed at any scale and place: no gap, no leak (validate --source).
      validate::CrackOptions co;
      co.leak_rays = 4000;
      const validate::CrackReport cracks = validate::measure_cracks(scene, {m.positions, m.triangles}, co);
      EXPECT_EQ(cracks.gaps, 0u);
      EXPECT_EQ(cracks.leaks, 0u);
      if (min_checked > 0 && cracks.interior_edges > 100) {
        EXPECT_GT(cracks.rays_tested, 0u);
      }
    }
    const uint32_t* source_ids = scene.source_triangle_ids();
    ASSERT_NE(source_ids, nullptr);

    // Decode error per hit id: its corners against the source triangle's nearest corners; and
    // per source triangle, the largest over the ids it became.
    auto decode_error = [&](uint32_t id) {
      const Triangle t = scene.triangle(id);
      const auto& s = m.triangles[source_ids[id]];
      double e = 0;
      for (int k = 0; k < 3; ++k) {
        const std::array<double, 3> w = scene.to_world(t.p[k]);
        double best = INFINITY;
        for (int j = 0; j < 3; ++j) best = std::min(best, norm(sub(w, m.positions[s[j]])));
        e = std::max(e, best);
      }
      return e;
    };

    std::vector<double> id_error(scene.id_count(), 0), source_error(m.triangles.size(), 0);
    for (uint32_t id = 0; id < scene.id_count(); ++id) {
      if (scene.is_absent(id)) continue;
      id_error[id] = decode_error(id);
      source_error[source_ids[id]] = std::max(source_error[source_ids[id]], id_error[id]);
    }

    // The conditioning of each source triangle, longest edge^2 / twice its area (>= 1): a float
    // triangle test's t, hence the hit point, is that much less accurate on a sliver.
    std::vector<double> kappa(m.triangles.size(), 1.0);
    for (size_t i = 0; i < m.triangles.size(); ++i) {
      const auto& tr = m.triangles[i];
      const V3 &a = m.positions[tr[0]], &b = m.positions[tr[1]], &c = m.positions[tr[2]];
      const double l = std::max({norm(sub(b, a)), norm(sub(c, b)), norm(sub(a, c))});
      const double twice_area = norm(cross(sub(b, a), sub(c, a)));
      kappa[i] = twice_area > 0 ? std::max(1.0, l * l / twice_area) : INFINITY;
    }
    uint64_t hits = 0, mismatches = 0, bound_failures = 0, late = 0, missed = 0, checked = 0;
    double worst_ratio = 0;
    // One hit of the ray (o, d) (double world values of what was traced) against the bound and
    // the double reference. frame_term: F of the bound.
    auto check_hit = [&](const V3& o, const V3& d, float t, uint32_t prim, double frame_term) {
      const double dl = norm(d);
      const Reference ref = reference_hit(m, o, d);
      const bool clear = ref.tri != kNone && ref.cosine >= 0.05;  // a square crossing
      if (prim == kInvalidId) {
        // A miss is wrong where the source is hit squarely well inside a triangle.
        const double b = ref.tri == kNone ? 0
                         : source_error[ref.tri] + 0x1p-20 * (ref.t * dl + diag + frame_term) * kappa[ref.tri];
        if (clear && ref.margin > 4 * b / ref.cosine && ++missed <= 3)
          ADD_FAILURE() << "miss; the source is hit at t=" << ref.t << " with margin " << ref.margin;
        return;
      }
      ++hits;
      const V3 p = add(o, mul(d, double(t)));
      const uint32_t src = source_ids[prim];
      ASSERT_LT(src, m.triangles.size());
      const auto& s = m.triangles[src];
      const double bound = id_error[prim] + 0x1p-20 * (double(t) * dl + diag + frame_term) * kappa[src];
      const double dist = distance_to_triangle(p, m.positions[s[0]], m.positions[s[1]], m.positions[s[2]]);
      if (!(dist <= bound) && ++bound_failures <= 3)
        ADD_FAILURE() << "hit point " << dist << " from its source triangle, bound " << bound;
      worst_ratio = std::max(worst_ratio, dist / bound);
      if (!clear) return;
      // Not later than the first source triangle allows.
      const double ref_bound = source_error[ref.tri] + 0x1p-20 * (ref.t * dl + diag + frame_term) * kappa[ref.tri];
      if (ref.margin <= 4 * ref_bound / ref.cosine) return;
      ++checked;
      if (!(double(t) * dl <= ref.t * dl + ref_bound / ref.cosine) && ++late <= 3)
        ADD_FAILURE() << "hit at t=" << t << " beyond the source's first hit at t=" << ref.t;
    };
    for (const AimedRay& a : rays) {
      const Hit got = scene.intersect(a.ray);
      const Hit expected = brute_force(scene, a.ray);
      if (!same_bits(got, expected) && ++mismatches <= 3)
        ADD_FAILURE() << "traversal t=" << got.t << " id=" << got.prim << ", brute force t=" << expected.t
                      << " id=" << expected.prim;
      // The binary traversal, the GPU's, as well.
      const Hit binary = qbvh16::trace(scene.view(), a.ray, false);
      if (!same_bits(binary, expected) && ++mismatches <= 3)
        ADD_FAILURE() << "binary traversal t=" << binary.t << " id=" << binary.prim << ", brute force t="
                      << expected.t << " id=" << expected.prim;
      const V3 o{a.ray.org[0], a.ray.org[1], a.ray.org[2]}, d{a.ray.dir[0], a.ray.dir[1], a.ray.dir[2]};
      const double frame_term =
          v.framed ? norm(sub(o, V3{v.frame_origin[0], v.frame_origin[1], v.frame_origin[2]})) : 0.0;
      check_hit(o, d, got.t, got.prim, frame_term);
      if (!v.framed) continue;
      // The same ray given in local space, as an application that keeps its rays there would:
      // its origin keeps the precision of the double origin, so F = 0.
      Ray local = a.ray;
      for (int k = 0; k < 3; ++k)
        local.org[k] = float((a.origin[k] - v.frame_origin[k]) * v.frame_to_local);
      const Hit lh = trace_local(v, local, false);
      V3 ow;
      for (int k = 0; k < 3; ++k) ow[k] = v.frame_origin[k] + double(local.org[k]) * v.frame_to_world;
      check_hit(ow, d, float(double(lh.t) * v.frame_to_world), lh.prim, 0.0);
    }
    EXPECT_EQ(mismatches, 0u);
    EXPECT_EQ(bound_failures, 0u) << "worst distance / bound " << worst_ratio;
    EXPECT_EQ(late, 0u) << "hits beyond the source's first hit";
    EXPECT_EQ(missed, 0u) << "misses where the source is hit squarely";
    EXPECT_GE(double(checked), min_checked * double(rays.size())) << "too few rays crossed the source squarely";
    std::printf("[ %-28s %-10s leaf %2u ] %3llu hits, %3llu checked, worst distance / bound %.3g%s\n", name.c_str(),
                compiler::mode_name(mc.mode), mc.leaf_size, (unsigned long long)hits, (unsigned long long)checked,
                worst_ratio, v.framed ? " (framed; local rays too)" : "");
  }
}

const SourceMesh& fandisk() {
  static const SourceMesh m = compiler::import_mesh(cgal_mesh("fandisk.off"));
  return m;
}

// --- extreme coordinates ------------------------------------------------------------------

TEST(Extreme, HugeCoordinates) { check_case("fandisk x 1e30", transformed(fandisk(), 1e30, {0, 0, 0})); }
TEST(Extreme, TinyCoordinates) { check_case("fandisk x 1e-30", transformed(fandisk(), 1e-30, {0, 0, 0})); }
TEST(Extreme, DenormalCoordinates) {
  // Every coordinate below FLT_MIN (1.2e-38): denormal as float32.
  check_case("fandisk x 1e-39", transformed(fandisk(), 1e-39, {1e-39, 0, 0}));
}
TEST(Extreme, SmallDetailedObjectFarFromTheOrigin) {
  // A 1-unit part at 1e7: float32 world steps there are 1, so without a frame it collapses.
  check_case("fandisk size 1 at 1e7", transformed(fandisk(), 1.0 / diagonal(fandisk()), {1e7, -1e7, 1e7}));
}
TEST(Extreme, MillimetrePartBesideAKilometrePart) {
  const double s = 1.0 / diagonal(fandisk());
  const SourceMesh km = transformed(fandisk(), 1000 * s, {0, 0, 0});
  SourceMesh mm = transformed(fandisk(), 1e-3 * s, {300, 200, 100});
  for (uint32_t& material : mm.triangle_material) material = 1;
  SourceMesh both = merged(km, mm);
  both.material_count = 2;
  check_case("1 km and 1 mm", both);
  // And rays at the small part alone: its triangles are 1e-6 of the scene.
  check_case("1 mm part alone among its rays", mm);
}

TEST(Extreme, LimitsAreHardErrors) {
  // Beyond float range no ray can reach a vertex; a scene that needs a frame refuses --frame never.
  auto error_of = [](const SourceMesh& m, compiler::FramePolicy frame) {
    compiler::CompileOptions o;
    o.frame = frame;
    try {
      compiler::compile_mesh(m, o, nullptr);
    } catch (const compiler::WriteError& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  EXPECT_NE(error_of(transformed(fandisk(), 1e39, {0, 0, 0}), compiler::FramePolicy::Auto).find("float range"),
            std::string::npos);
  EXPECT_NE(error_of(transformed(fandisk(), 1e30, {0, 0, 0}), compiler::FramePolicy::Never).find("needs a frame"),
            std::string::npos);
  EXPECT_EQ(error_of(fandisk(), compiler::FramePolicy::Never), "");
}

// --- stiff and degenerate geometry -----------------------------------------------------------

TEST(Extreme, SliversOfAspectRatio1e7) {
  // A fan of 64 slivers, each 1 long and 1.6e-7 wide at its far end.
  std::vector<V3> p = {{0, 0, 0}};
  std::vector<std::array<uint32_t, 3>> t;
  for (int i = 0; i <= 64; ++i) p.push_back({1.0, i * 1e-7 / 64 * 100, 0.5 * i * 1e-7});
  for (uint32_t i = 1; i <= 64; ++i) t.push_back({0, i, i + 1});
  // ...beside an ordinary triangle so that the scene is not all sliver.
  const uint32_t b = uint32_t(p.size());
  p.insert(p.end(), {{0, 1, 0}, {1, 1, 0}, {0, 2, 0}});
  t.push_back({b, b + 1, b + 2});
  check_case("slivers", mesh_of(p, t), 100, 0.0);
}

TEST(Extreme, ZeroAreaDuplicateCoincidentAndNonManifoldFaces) {
  std::vector<V3> p = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {1, 1, 0}, {0.5, 0.5, 1}, {0.5, 0.5, -1},
                       {0, 0, 0},  // coincident with vertex 0 (a separate index)
                       {2, 0, 0}, {3, 0, 0}, {4, 0, 0}};  // collinear
  std::vector<std::array<uint32_t, 3>> t = {
      {0, 1, 2}, {1, 3, 2},            // a square
      {0, 1, 2},                        // duplicate of the first
      {0, 1, 4}, {0, 1, 5}, {1, 0, 4},  // edge 0-1 shared by four faces (non-manifold)
      {6, 1, 3},                        // uses the coincident copy of vertex 0
      {7, 8, 9}, {7, 7, 8}, {9, 9, 9},  // zero area: collinear, repeated, all one point
  };
  check_case("degenerate", mesh_of(p, t), 200);
}

TEST(Extreme, FlatScene) { check_case("flat 32x32", flat_grid(32)); }

TEST(Extreme, SingleTriangleAndSingleQuad) {
  check_case("one triangle", mesh_of({{0, 0, 0}, {1, 0, 0}, {0, 1, 0}}, {{0, 1, 2}}), 50);
  check_case("one quad", mesh_of({{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}}, {{0, 1, 2}, {0, 2, 3}}), 50);
}

TEST(Extreme, LeafWhoseVerticesAllCoincide) {
  // 40 triangles collapsed onto one point far from a normal triangle: the leaves holding them
  // have zero extent (no division by zero in the encode), and they can never be hit.
  std::vector<V3> p = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}};
  std::vector<std::array<uint32_t, 3>> t = {{0, 1, 2}};
  for (int i = 0; i < 40; ++i) {
    const uint32_t b = uint32_t(p.size());
    p.insert(p.end(), {{5, 5, 5}, {5, 5, 5}, {5, 5, 5}});
    t.push_back({b, b + 1, b + 2});
  }
  check_case("coincident leaf", mesh_of(p, t), 50);
  // The same alone: a scene of nothing but a point compiles and validates, and no ray hits it.
  std::vector<V3> q(p.begin() + 3, p.end());
  std::vector<std::array<uint32_t, 3>> u;
  for (uint32_t i = 0; i < 40; ++i) u.push_back({3 * i, 3 * i + 1, 3 * i + 2});
  for (const ModeCase& mc : kModes) {
    compiler::CompileOptions o;
    o.mode = mc.mode;
    o.leaf_size = mc.leaf_size;
    std::vector<uint8_t> bytes;
    ASSERT_NO_THROW(bytes = compiler::compile_mesh(mesh_of(q, u), o, nullptr));
    EXPECT_TRUE(validate::validate_bytes(bytes.data(), bytes.size(), "point").valid());
    const Scene scene = Scene::from_bytes(bytes.data(), bytes.size(), "point");
    const Ray ray{{0, 0, 0}, 0, {1, 1, 1}, kInfinity};
    EXPECT_EQ(scene.intersect(ray).prim, kInvalidId);
  }
}

// --- extreme rays -------------------------------------------------------------------------------

TEST(ExtremeRays, AxisParallelZeroNegativeZeroOnSurfaceDegenerateIntervalsNanAndHugeTmax) {
  const SourceMesh m = fandisk();
  for (const ModeCase& mc : kModes) {
    SCOPED_TRACE(compiler::mode_name(mc.mode));
    for (compiler::FramePolicy frame : {compiler::FramePolicy::Never, compiler::FramePolicy::Always}) {
      compiler::CompileOptions o;
      o.mode = mc.mode;
      o.leaf_size = mc.leaf_size;
      o.frame = frame;
      const std::vector<uint8_t> bytes = compiler::compile_mesh(m, o, nullptr);
      const Scene scene = Scene::from_bytes(bytes.data(), bytes.size(), "fandisk");
      const FileHeader& h = scene.header();
      std::vector<Ray> rays;
      std::mt19937_64 rng(5);
      std::uniform_real_distribution<double> u01(0, 1);
      // Axis-parallel rays with +0 and -0 in the other components, both ways along each axis.
      for (int i = 0; i < 60; ++i)
        for (int axis = 0; axis < 3; ++axis)
          for (float sign : {1.0f, -1.0f}) {
            Ray r{};
            for (int a = 0; a < 3; ++a) {
              r.org[a] = float(h.scene_min[a] + u01(rng) * (h.scene_max[a] - h.scene_min[a]));
              r.dir[a] = (i & 1) ? -0.0f : 0.0f;
            }
            r.org[axis] = float(sign > 0 ? h.scene_min[axis] - 1 : h.scene_max[axis] + 1);
            r.dir[axis] = sign;
            r.tmin = 0;
            r.tmax = kInfinity;
            rays.push_back(r);
          }
      // Rays starting on the surface: at a decoded vertex, leaving along a random direction.
      for (uint32_t id = 0; id < scene.id_count(); id += 97) {
        if (scene.is_absent(id)) continue;
        const Triangle t = scene.triangle(id);
        const std::array<double, 3> w = scene.to_world(t.p[0]);
        Ray r{{float(w[0]), float(w[1]), float(w[2])}, 0, {float(u01(rng) - 0.5), float(u01(rng) - 0.5), 1}, kInfinity};
        rays.push_back(r);
      }
      uint64_t hits = 0;
      for (const Ray& r : rays) {
        const Hit got = scene.intersect(r);
        ASSERT_TRUE(same_bits(got, brute_force(scene, r)));
        ASSERT_TRUE(same_bits(qbvh16::trace(scene.view(), r, false), got));
        hits += got.prim != kInvalidId;
        // Huge tmax: FLT_MAX gives the same hit as +inf.
        Ray big = r;
        big.tmax = std::numeric_limits<float>::max();
        ASSERT_TRUE(same_bits(scene.intersect(big), got));
        if (got.prim == kInvalidId) continue;
        // tmin = tmax = the hit's t: that hit (or an equal-t one with a smaller id); just past
        // it on either side: no hit at all.
        Ray exact = r;
        exact.tmin = exact.tmax = got.t;
        const Hit at = scene.intersect(exact);
        EXPECT_EQ(at.t, got.t);
        EXPECT_LE(at.prim, got.prim);
        Ray before = r;
        before.tmin = before.tmax = std::nextafter(got.t, -kInfinity);
        EXPECT_TRUE(same_bits(scene.intersect(before), brute_force(scene, before)));
        // A NaN in any of the eight values is a defined miss.
        for (int k = 0; k < 8; ++k) {
          Ray bad = r;
          reinterpret_cast<float*>(&bad)[k] = std::numeric_limits<float>::quiet_NaN();
          EXPECT_EQ(scene.intersect(bad).prim, kInvalidId) << "NaN in field " << k;
          EXPECT_EQ(scene.occluded(bad).prim, kInvalidId) << "NaN in field " << k;
        }
        // tmin > tmax is a defined miss too.
        Ray inverted = r;
        inverted.tmin = 2;
        inverted.tmax = 1;
        EXPECT_EQ(scene.intersect(inverted).prim, kInvalidId);
      }
      EXPECT_GT(hits, rays.size() / 4);
    }
  }
}

}  // namespace
}  // namespace qbvh16::test
