// triangulation_test.cpp - polygons become triangles that tile them exactly (issue 12, part 2).
//
// Unit tests of detail::triangulate_polygon on convex, concave, comb and letter outlines,
// bridged rings, nearly-degenerate and non-planar faces, in every axis plane and both windings;
// then end to end: OFF and PLY files with such polygons, compiled in float mode, decoded, and
// the decoded triangles' total area compared with the polygons' vector area (Newell). Every
// concave case is also run through the old fan to show that it tells the two apart.

#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <fstream>
#include <set>
#include <string>
#include <vector>

#include "import/polygon_triangulation.h"
#include "test_util.h"

namespace qbvh16::test {
namespace {

using compiler::detail::triangulate_polygon;
using V3 = std::array<double, 3>;
using Tri = std::array<uint32_t, 3>;

// --- geometry --------------------------------------------------------------------------------

V3 sub(const V3& a, const V3& b) { return {a[0] - b[0], a[1] - b[1], a[2] - b[2]}; }
V3 cross(const V3& a, const V3& b) {
  return {a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]};
}
double dot(const V3& a, const V3& b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
double norm(const V3& a) { return std::sqrt(dot(a, a)); }

// A polygon: its corner positions and the face (indices into them, repeats allowed).
struct Polygon {
  std::vector<V3> positions;
  std::vector<uint32_t> face;
};

// A polygon from one 2D outline; each point is one corner, in order.
Polygon outline(const std::vector<std::array<double, 2>>& points) {
  Polygon p;
  for (const auto& q : points) {
    p.face.push_back(uint32_t(p.positions.size()));
    p.positions.push_back({q[0], q[1], 0.0});
  }
  return p;
}

// Twice the vector area: Newell's sum of cross products, relative to the first corner.
V3 newell(const Polygon& p) {
  V3 n{0, 0, 0};
  const V3& o = p.positions[p.face[0]];
  for (size_t i = 0; i < p.face.size(); ++i) {
    const V3 c = cross(sub(p.positions[p.face[i]], o), sub(p.positions[p.face[(i + 1) % p.face.size()]], o));
    for (int a = 0; a < 3; ++a) n[a] += c[a];
  }
  return n;
}

V3 triangle_normal(const Polygon& p, const Tri& t) {  // twice the vector area
  return cross(sub(p.positions[t[1]], p.positions[t[0]]), sub(p.positions[t[2]], p.positions[t[0]]));
}

std::vector<Tri> triangulate(const Polygon& p) {
  std::vector<Tri> out;
  triangulate_polygon(p.positions, p.face, out);
  return out;
}

std::vector<Tri> fan(const Polygon& p) {  // what the importers did before
  std::vector<Tri> out;
  for (size_t i = 1; i + 1 < p.face.size(); ++i) out.push_back({p.face[0], p.face[i], p.face[i + 1]});
  return out;
}

// Sum of the triangles' unsigned areas over the polygon's area: 1 when they tile it.
double area_ratio(const Polygon& p, const std::vector<Tri>& tris) {
  double sum = 0;
  for (const Tri& t : tris) sum += norm(triangle_normal(p, t)) / 2;
  return sum / (norm(newell(p)) / 2);
}

// The properties of an exact tiling of a planar polygon, as gtest failures:
//  * only the polygon's own indices are used;
//  * at most n - 2 triangles (a hole's bridge merges corners, so it may be fewer);
//  * the triangles' vector areas add up to the polygon's (Newell);
//  * every triangle has the polygon's orientation (never a negative dot with its normal);
//  * they do not overlap: their unsigned areas add up to the polygon's area too.
// `tolerance` is relative to the polygon's area.
::testing::AssertionResult tiles(const Polygon& p, const std::vector<Tri>& tris, double tolerance = 1e-12) {
  const std::set<uint32_t> own(p.face.begin(), p.face.end());
  for (const Tri& t : tris)
    for (uint32_t v : t)
      if (!own.count(v)) return ::testing::AssertionFailure() << "index " << v << " is not a corner";
  if (tris.size() + 2 > p.face.size())
    return ::testing::AssertionFailure() << tris.size() << " triangles for " << p.face.size() << " corners";
  const V3 n = newell(p);
  const double area = norm(n) / 2;
  V3 vector_sum{0, 0, 0};
  double unsigned_sum = 0;
  for (const Tri& t : tris) {
    const V3 tn = triangle_normal(p, t);
    if (dot(tn, n) < 0)
      return ::testing::AssertionFailure() << "triangle " << t[0] << " " << t[1] << " " << t[2]
                                           << " is turned against the polygon";
    for (int a = 0; a < 3; ++a) vector_sum[a] += tn[a] / 2;
    unsigned_sum += norm(tn) / 2;
  }
  const double vector_error = norm(sub(vector_sum, V3{n[0] / 2, n[1] / 2, n[2] / 2}));
  if (!(vector_error <= tolerance * area))
    return ::testing::AssertionFailure() << "vector area off by " << vector_error << " of " << area;
  if (!(std::fabs(unsigned_sum - area) <= tolerance * area))
    return ::testing::AssertionFailure() << "unsigned area " << unsigned_sum << " for a polygon of area " << area
                                         << " (ratio " << unsigned_sum / area << ")";
  return ::testing::AssertionSuccess();
}

// --- the polygons ------------------------------------------------------------------------------

// An L whose first corner is the outer end of its foot: the fan from there cuts across the notch.
Polygon l_shape() { return outline({{2, 0}, {2, 1}, {1, 1}, {1, 2}, {0, 2}, {0, 0}}); }

// A comb of `teeth` teeth 1 wide, 5 high, 1 apart on a base 1 high, starting at the bottom
// right corner: every gap between two teeth has two reflex corners.
Polygon comb(int teeth) {
  std::vector<std::array<double, 2>> pts;
  const double w = 2.0 * teeth - 1;
  pts.push_back({w, 0});
  for (int t = teeth - 1; t >= 0; --t) {
    const double x = 2.0 * t;
    pts.push_back({x + 1, 6});
    pts.push_back({x, 6});
    if (t > 0) {
      pts.push_back({x, 1});
      pts.push_back({x - 1, 1});
    }
  }
  pts.push_back({0, 0});
  // The first tooth's right edge goes from (w, 0) straight up to (w, 6).
  return outline(pts);
}

// The letter E as a CAD or font export writes it, starting at the tip of the middle bar.
Polygon letter_e() {
  return outline({{3, 2.5}, {1, 2.5}, {1, 4}, {4, 4}, {4, 5}, {0, 5}, {0, 0}, {4, 0}, {4, 1},
                  {1, 1}, {1, 1.5}, {3, 1.5}});
}

// A spiral corridor 1 wide between two Archimedean arms 2 apart, `turns` times round, 64
// corners per turn on each wall: a long chain of reflex corners on the inner wall.
Polygon spiral(int turns) {
  std::vector<std::array<double, 2>> outer, inner;
  const int steps = 64 * turns;
  for (int k = 0; k <= steps; ++k) {
    const double theta = 2 * M_PI * k / 64;
    const double r = 2 + theta / M_PI;  // 2 further out per turn
    outer.push_back({r * std::cos(theta), r * std::sin(theta)});
    inner.push_back({(r - 1) * std::cos(theta), (r - 1) * std::sin(theta)});
  }
  std::vector<std::array<double, 2>> pts(outer.rbegin(), outer.rend());  // outer wall inwards...
  pts.insert(pts.end(), inner.begin(), inner.end());                     // ...inner wall outwards
  return outline(pts);
}

// A 4x4 square with a 2x2 hole, as one face: the outer ring counter-clockwise, a bridge from
// outer corner 0 to inner corner 4, the inner ring clockwise, and the bridge back. Corners 0 and
// 4 are repeated indices. With `duplicate_corners`, the bridge's second visit uses fresh
// indices at the same positions instead (an exporter that does not share vertices).
Polygon ring(bool duplicate_corners = false) {
  Polygon p;
  p.positions = {{0, 0, 0}, {4, 0, 0}, {4, 4, 0}, {0, 4, 0}, {1, 1, 0}, {1, 3, 0}, {3, 3, 0}, {3, 1, 0}};
  uint32_t again0 = 0, again4 = 4;
  if (duplicate_corners) {
    p.positions.push_back(p.positions[0]);
    p.positions.push_back(p.positions[4]);
    again0 = 8, again4 = 9;
  }
  p.face = {0, 1, 2, 3, again0, 4, 5, 6, 7, again4};
  return p;
}

// A 9x3 rectangle with two square holes, bridged from the bottom edge up to each hole.
Polygon two_holes() {
  Polygon p;
  p.positions = {{0, 0, 0}, {9, 0, 0}, {9, 3, 0}, {0, 3, 0},  // outer
                 {2, 0, 0}, {2, 1, 0}, {1, 1, 0}, {1, 2, 0}, {2, 2, 0},  // hole 1 hangs below (2, 1)
                 {6, 0, 0}, {6, 1, 0}, {5, 1, 0}, {5, 2, 0}, {6, 2, 0}};  // hole 2
  // Walk the bottom edge, going up each bridge, round the hole clockwise, and back down.
  // Each hole is walked clockwise, against the outer ring: (2,1) (1,1) (1,2) (2,2) (2,1).
  p.face = {0, 4, 5, 6, 7, 8, 5, 4, 9, 10, 11, 12, 13, 10, 9, 1, 2, 3};
  return p;
}

// The polygon's corners placed in another axis plane (the outline's x, y become coordinates
// `a`, `b`; the third is `height`) and, with `flip`, walked the other way round.
Polygon in_plane(Polygon p, int a, int b, double height, bool flip) {
  for (V3& q : p.positions) {
    V3 r{height, height, height};
    r[a] = q[0];
    r[b] = q[1];
    q = r;
  }
  if (flip) std::reverse(p.face.begin(), p.face.end());
  return p;
}

// --- convex polygons keep the fan --------------------------------------------------------------

TEST(Triangulation, TriangleAppendedAsIs) {
  const Polygon p = outline({{0, 0}, {1, 0}, {0, 1}});
  EXPECT_EQ(triangulate(p), (std::vector<Tri>{{0, 1, 2}}));
  // Even a degenerate one: the compiler decides about those.
  Polygon d = outline({{0, 0}, {1, 0}, {2, 0}});
  EXPECT_EQ(triangulate(d), (std::vector<Tri>{{0, 1, 2}}));
}

TEST(Triangulation, ConvexKeepsTheFan) {
  std::vector<Polygon> convex = {outline({{0, 0}, {1, 0}, {1, 1}, {0, 1}}),
                                 outline({{0, 0}, {3, 0.5}, {2.5, 2}, {-1, 1}})};
  std::vector<std::array<double, 2>> circle;
  for (int i = 0; i < 20; ++i) circle.push_back({std::cos(i * 0.1 * M_PI), std::sin(i * 0.1 * M_PI)});
  convex.push_back(outline(circle));
  for (const Polygon& base : convex)
    for (int plane = 0; plane < 3; ++plane)
      for (bool flip : {false, true}) {
        const Polygon p = in_plane(base, (plane + 1) % 3, (plane + 2) % 3, 0.25, flip);
        const std::vector<Tri> t = triangulate(p);
        EXPECT_EQ(t, fan(p)) << base.face.size() << " corners, plane " << plane << " flip " << flip;
        EXPECT_TRUE(tiles(p, t));
      }
}

TEST(Triangulation, QuadWithOneReflexCorner) {
  // A dart, its reflex corner rotated to each position: split along the diagonal from the reflex
  // corner; where that is 0-2, the fan itself.
  const std::vector<std::array<double, 2>> dart = {{0, 0}, {1, 0.25}, {2, 0}, {1, 2}};  // reflex: 1
  for (int rotate = 0; rotate < 4; ++rotate)
    for (bool flip : {false, true}) {
      std::vector<std::array<double, 2>> pts;
      for (int i = 0; i < 4; ++i) pts.push_back(dart[(i + rotate) % 4]);
      const Polygon p = in_plane(outline(pts), 0, 1, 0, flip);
      const std::vector<Tri> t = triangulate(p);
      EXPECT_TRUE(tiles(p, t)) << rotate << " " << flip;
      const bool reflex_on_0_2 = (rotate % 2 == 1) != flip;  // corner 1 of the dart at 0 or 2
      EXPECT_EQ(t == fan(p), reflex_on_0_2) << rotate << " " << flip;
      EXPECT_EQ(tiles(p, fan(p)), reflex_on_0_2) << rotate << " " << flip;
    }
  // A bow tie (its edges cross): two triangles of its own corners that keep its vector area.
  const Polygon bow = outline({{0, 0}, {2, 1}, {2, 0}, {0, 1.5}});
  const std::vector<Tri> t = triangulate(bow);
  ASSERT_EQ(t.size(), 2u);
  V3 sum{0, 0, 0};
  for (const Tri& tri : t)
    for (int a = 0; a < 3; ++a) sum[a] += triangle_normal(bow, tri)[a];
  EXPECT_NEAR(norm(sub(sum, newell(bow))), 0.0, 1e-12);
}

// --- concave polygons --------------------------------------------------------------------------

struct Case {
  const char* name;
  Polygon polygon;
};

std::vector<Case> concave_cases() {
  return {{"L", l_shape()},       {"comb10", comb(10)},   {"letterE", letter_e()},
          {"spiral12", spiral(12)}, {"ring", ring()},     {"ring_duplicate_corners", ring(true)},
          {"two_holes", two_holes()}};
}

TEST(Triangulation, ConcaveTilesExactlyWhereTheFanDoesNot) {
  for (const Case& c : concave_cases()) {
    const std::vector<Tri> t = triangulate(c.polygon);
    EXPECT_TRUE(tiles(c.polygon, t)) << c.name;
    // The old fan covers area outside the polygon (or turns triangles over): the case tells.
    EXPECT_FALSE(tiles(c.polygon, fan(c.polygon))) << c.name;
    std::printf("%-24s fan area ratio %8.4f, now %.15f (%zu triangles)\n", c.name,
                area_ratio(c.polygon, fan(c.polygon)), area_ratio(c.polygon, t), t.size());
  }
}

TEST(Triangulation, EveryAxisPlaneAndBothWindings) {
  for (const Case& c : concave_cases())
    for (int plane = 0; plane < 3; ++plane)
      for (bool flip : {false, true})
        for (bool swap : {false, true}) {
          const int a = (plane + 1) % 3, b = (plane + 2) % 3;
          const Polygon p = in_plane(c.polygon, swap ? b : a, swap ? a : b, -3.5, flip);
          EXPECT_TRUE(tiles(p, triangulate(p))) << c.name << " plane " << plane << " flip " << flip
                                               << " swap " << swap;
        }
}

TEST(Triangulation, BridgedRingKeepsItsHole) {
  // Area 16 - 4; a triangle over the hole would add to the unsigned sum (tiles() checks that),
  // and every triangle uses both rings' corners only.
  const Polygon p = ring();
  const std::vector<Tri> t = triangulate(p);
  EXPECT_DOUBLE_EQ(norm(newell(p)) / 2, 12.0);
  EXPECT_TRUE(tiles(p, t));
  EXPECT_EQ(t.size(), 8u);  // 8 distinct corners, one hole: 8 + 2 - 2
  for (const Tri& tri : t) {  // no triangle inside the hole: its centroid is outside (1,3)^2
    double cx = 0, cy = 0;
    for (uint32_t v : tri) cx += p.positions[v][0] / 3, cy += p.positions[v][1] / 3;
    EXPECT_FALSE(cx > 1 && cx < 3 && cy > 1 && cy < 3) << tri[0] << " " << tri[1] << " " << tri[2];
  }
}

// --- nearly degenerate -------------------------------------------------------------------------

// No triangle of zero area: where a fan would leave degenerate slivers along collinear runs.
::testing::AssertionResult no_zero_area(const Polygon& p, const std::vector<Tri>& tris) {
  for (const Tri& t : tris)
    if (norm(triangle_normal(p, t)) == 0)
      return ::testing::AssertionFailure() << "zero-area triangle " << t[0] << " " << t[1] << " " << t[2];
  return ::testing::AssertionSuccess();
}

TEST(Triangulation, CollinearRunsTileWithoutZeroAreaTriangles) {
  // A 1 x 1 square with 7 corners on each of its bottom and left edges: weakly convex, so not
  // the fan (whose triangles along the two edges at corner 0 would have zero area).
  std::vector<std::array<double, 2>> pts;
  for (int i = 0; i < 8; ++i) pts.push_back({i / 8.0, 0});
  pts.push_back({1, 0});
  pts.push_back({1, 1});
  for (int i = 0; i < 8; ++i) pts.push_back({0, 1 - i / 8.0});
  const Polygon p = outline(pts);
  const std::vector<Tri> t = triangulate(p);
  EXPECT_TRUE(tiles(p, t));
  EXPECT_TRUE(no_zero_area(p, t));
  EXPECT_FALSE(no_zero_area(p, fan(p)));  // the fan had them
  // A quad that repeats its last corner (a triangle written as a quad): one proper triangle.
  Polygon q = outline({{0, 0}, {1, 0}, {0, 1}});
  q.face = {0, 1, 2, 2};
  const std::vector<Tri> tq = triangulate(q);
  EXPECT_TRUE(tiles(q, tq));
  EXPECT_TRUE(no_zero_area(q, tq));
  EXPECT_EQ(tq.size(), 1u);
}

TEST(Triangulation, ThinSliversTileExactly) {
  // A concave sliver 2^-20 thick over 1000 units, its reflex corner 2^-23 above the base, also
  // moved 2^20 away from the origin: the exact predicates still see which way it turns.
  for (double offset : {0.0, 1048576.0}) {
    const double h = std::ldexp(1.0, -20), dip = std::ldexp(1.0, -23);
    const Polygon p = outline({{offset + 0, 0}, {offset + 1000, 0}, {offset + 1000, h},
                               {offset + 500, dip}, {offset + 0, h}});
    const std::vector<Tri> t = triangulate(p);
    EXPECT_TRUE(tiles(p, t, 1e-9)) << offset;
    EXPECT_FALSE(tiles(p, fan(p), 1e-9)) << offset;
    EXPECT_TRUE(no_zero_area(p, t));
    // A comb whose teeth are slivers: 2^-20 wide, 1 high.
    std::vector<std::array<double, 2>> pts{{offset + 10 * h, 0}};
    for (int k = 4; k >= 0; --k) {
      pts.push_back({offset + (2 * k + 1) * h, 1});
      pts.push_back({offset + 2 * k * h, 1});
      if (k > 0) pts.push_back({offset + 2 * k * h, h}), pts.push_back({offset + (2 * k - 1) * h, h});
    }
    pts.push_back({offset, 0});
    const Polygon c = outline(pts);
    EXPECT_TRUE(tiles(c, triangulate(c), 1e-9)) << offset;
    EXPECT_FALSE(tiles(c, fan(c), 1e-9)) << offset;
  }
}

TEST(Triangulation, AllCollinearKeepsTheFanOfZeroArea) {
  const Polygon p = outline({{0, 0}, {1, 0}, {3, 0}, {2, 0}});
  const std::vector<Tri> t = triangulate(p);
  EXPECT_EQ(t, fan(p));
  for (const Tri& tri : t) EXPECT_EQ(norm(triangle_normal(p, tri)), 0.0);
}

TEST(Triangulation, NonFiniteCornersKeepTheFan) {
  // import_mesh rejects them afterwards; until then they must not reach the exact predicates.
  for (double bad : {NAN, INFINITY}) {
    Polygon p = l_shape();
    p.positions[3][1] = bad;
    EXPECT_EQ(triangulate(p), fan(p));
  }
}

// --- non-planar faces --------------------------------------------------------------------------

// For a non-planar face the triangles' vector areas still add up to Newell's (any triangulation
// of the boundary does), each is turned the polygon's way, and their projections onto the
// plane the polygon is seen in do not overlap.
::testing::AssertionResult splits_sensibly(const Polygon& p, const std::vector<Tri>& tris, int drop_axis) {
  Polygon flat = p;
  for (V3& q : flat.positions) q[drop_axis] = 0;
  const ::testing::AssertionResult projected = tiles(flat, tris);
  if (!projected) return projected;
  V3 sum{0, 0, 0};
  const V3 n = newell(p);
  for (const Tri& t : tris) {
    const V3 tn = triangle_normal(p, t);
    if (dot(tn, n) < 0) return ::testing::AssertionFailure() << "a triangle turned against the polygon";
    for (int a = 0; a < 3; ++a) sum[a] += tn[a];
  }
  if (!(norm(sub(sum, n)) <= 1e-12 * norm(n))) return ::testing::AssertionFailure() << "vector area differs";
  return ::testing::AssertionSuccess();
}

TEST(Triangulation, NonPlanarFacesSplitSensibly) {
  // A twisted quad and a saddle hexagon: convex seen from above, so still the fan.
  const Polygon twisted{{{0, 0, 0}, {1, 0, 0.3}, {1, 1, 0}, {0, 1, 0.3}}, {0, 1, 2, 3}};
  EXPECT_EQ(triangulate(twisted), fan(twisted));
  EXPECT_TRUE(splits_sensibly(twisted, triangulate(twisted), 2));
  Polygon saddle;
  for (int i = 0; i < 6; ++i) {
    saddle.face.push_back(uint32_t(i));
    saddle.positions.push_back({std::cos(i * M_PI / 3), std::sin(i * M_PI / 3), i % 2 ? 0.4 : -0.4});
  }
  EXPECT_TRUE(splits_sensibly(saddle, triangulate(saddle), 2));
  // A non-planar L (its arm rises): concave from above, so the projection's triangulation.
  Polygon rising = l_shape();
  for (V3& q : rising.positions) q[2] = 0.25 * q[1] * q[1];
  EXPECT_TRUE(splits_sensibly(rising, triangulate(rising), 2));
  EXPECT_FALSE(splits_sensibly(rising, fan(rising), 2));
}

TEST(Triangulation, FoldedFaceUsesTheHoleFilling) {
  // A 4 x 1 strip bent 135 degrees along x = 2, so that seen along its Newell normal the second
  // half folds back over the first: the projection's edges cross, and the 3D rule splits it
  // into each half's own two triangles (total area 4), where the fan from corner 0 cuts across.
  const double c = std::cos(0.75 * M_PI), s = std::sin(0.75 * M_PI);
  Polygon strip;
  strip.positions = {{0, 0, 0}, {2, 0, 0}, {2 + 2 * c, 0, 2 * s}, {2 + 2 * c, 1, 2 * s}, {2, 1, 0}, {0, 1, 0}};
  strip.face = {0, 1, 2, 3, 4, 5};
  const std::vector<Tri> t = triangulate(strip);
  double area = 0;
  V3 sum{0, 0, 0};
  for (const Tri& tri : t) {
    const V3 tn = triangle_normal(strip, tri);
    area += norm(tn) / 2;
    for (int a = 0; a < 3; ++a) sum[a] += tn[a];
    EXPECT_GE(dot(tn, newell(strip)), 0);
  }
  EXPECT_EQ(t.size(), 4u);
  EXPECT_NEAR(area, 4.0, 1e-12);
  EXPECT_NEAR(norm(sub(sum, newell(strip))), 0.0, 1e-12);
  EXPECT_GT(area_ratio(strip, fan(strip)) * norm(newell(strip)) / 2, 4.0 + 1e-3);
  // Two corners above one another (a wall folded under): the projection cannot hold them.
  Polygon wall = l_shape();
  wall.positions.push_back({1, 1, 1});  // above corner 2
  wall.face = {0, 1, 2, 6, 3, 4, 5};
  std::vector<Tri> tw = triangulate(wall);
  EXPECT_EQ(tw.size(), 5u);
  V3 wsum{0, 0, 0};
  for (const Tri& tri : tw) {
    const V3 tn = triangle_normal(wall, tri);
    for (int a = 0; a < 3; ++a) wsum[a] += tn[a];
  }
  EXPECT_NEAR(norm(sub(wsum, newell(wall))), 0.0, 1e-12);
}

TEST(Triangulation, LargeFoldedFaceStillSplits) {
  // The folded strip again with 300 corners along each long side: past the exact least-area
  // search, so CGAL's hole filling over the 3D Delaunay faces. n - 2 triangles that keep the
  // vector area and the winding; and far past every 3D search (5000 corners), the fan.
  for (const int per_side : {300, 2500}) {
    const double c = std::cos(0.75 * M_PI), s = std::sin(0.75 * M_PI);
    auto point = [&](double t, double y) -> V3 {  // t in [0, 4] along the strip
      return t <= 2 ? V3{t, y, 0} : V3{2 + (t - 2) * c, y, (t - 2) * s};
    };
    Polygon strip;
    for (int i = 0; i < per_side; ++i) strip.positions.push_back(point(4.0 * i / per_side, 0));
    for (int i = per_side; i > 0; --i) strip.positions.push_back(point(4.0 * i / per_side, 1));
    for (uint32_t i = 0; i < strip.positions.size(); ++i) strip.face.push_back(i);
    const std::vector<Tri> t = triangulate(strip);
    ASSERT_EQ(t.size(), strip.face.size() - 2) << per_side;
    if (per_side > 2000) {
      EXPECT_EQ(t, fan(strip));
      continue;
    }
    V3 sum{0, 0, 0};
    for (const Tri& tri : t) {
      const V3 tn = triangle_normal(strip, tri);
      for (int a = 0; a < 3; ++a) sum[a] += tn[a];
      // The hole filling keeps triangles of three corners on one long side, which are flat up
      // to rounding: turned against the polygon by no more than that.
      const V3 n = newell(strip);
      EXPECT_GE(dot(tn, n), -1e-12 * dot(n, n));
    }
    EXPECT_NEAR(norm(sub(sum, newell(strip))), 0.0, 1e-9);
  }
}

TEST(Triangulation, Deterministic) {
  for (const Case& c : concave_cases()) EXPECT_EQ(triangulate(c.polygon), triangulate(c.polygon)) << c.name;
}

// --- end to end: OFF and PLY files, compiled in float mode, decoded ---------------------------

// The same polygon with every coordinate rounded to float, so that a PLY file's float
// properties and the float-mode file hold exactly the positions the reference area is
// computed from.
Polygon to_float(Polygon p) {
  for (V3& q : p.positions)
    for (double& c : q) c = double(float(c));
  return p;
}

Polygon moved(Polygon p, double dx, double dy) {
  for (V3& q : p.positions) q[0] += dx, q[1] += dy;
  return p;
}

struct FileCase {
  const char* name;
  std::vector<Polygon> polygons;
  bool fan_is_wrong;  // the old fan covers area outside some polygon (or turns a triangle over)
  bool fan_is_flat;   // the old fan left triangles of no area (its total may still be right)
};

std::vector<FileCase> file_cases() {
  std::vector<std::array<double, 2>> hexagon, collinear;
  for (int i = 0; i < 6; ++i) hexagon.push_back({std::cos(i * M_PI / 3), std::sin(i * M_PI / 3)});
  for (int i = 0; i < 8; ++i) collinear.push_back({i / 8.0, 0});
  collinear.push_back({1, 0});
  collinear.push_back({1, 1});
  for (int i = 0; i < 8; ++i) collinear.push_back({0, 1 - i / 8.0});
  Polygon repeated = outline({{0, 0}, {1, 0}, {0, 1}});
  repeated.face = {0, 1, 2, 2};
  // Slivers 2^-20 thick: a concave one over 1000 units, and a comb of sliver teeth.
  const double h = std::ldexp(1.0, -20);
  std::vector<std::array<double, 2>> teeth{{10 * h, 0}};
  for (int k = 4; k >= 0; --k) {
    teeth.push_back({(2 * k + 1) * h, 1});
    teeth.push_back({2 * k * h, 1});
    if (k > 0) teeth.push_back({2 * k * h, h}), teeth.push_back({(2 * k - 1) * h, h});
  }
  teeth.push_back({0, 0});
  return {
      {"convex", {outline({{0, 0}, {1, 0}, {1, 1}, {0, 1}}), moved(outline(hexagon), 3, 0),
                  moved(outline({{0, 0}, {3, 0.5}, {2.5, 2}, {-1, 1}}), 6, 0)}, false, false},
      {"concave", {l_shape(), moved(comb(10), 3, 0), moved(letter_e(), 0, 7), moved(spiral(3), 30, 0)}, true, false},
      {"comb40", {comb(40)}, true, false},
      {"bridged_hole", {ring(), moved(ring(true), 5, 0), moved(two_holes(), 0, 5)}, true, false},
      {"slivers", {outline({{0, 0}, {1000, 0}, {1000, h}, {500, h / 8}, {0, h}}), moved(outline(teeth), 0, 3)},
       true, false},
      {"collinear_runs", {outline(collinear), moved(repeated, 2, 0)}, false, true},
  };
}

// Every triangle of a compiled file, decoded into world space: their total area, and how many
// have none.
struct Decoded {
  double area = 0;
  int flat = 0;
};

Decoded decode(const std::vector<uint8_t>& bytes) {
  const Scene scene = Scene::from_bytes(bytes.data(), bytes.size(), "triangulation");
  Decoded d;
  for (uint32_t id = 0; id < scene.id_count(); ++id) {
    if (scene.is_absent(id)) continue;
    const Triangle t = scene.triangle(id);
    const V3 a = scene.to_world(t.p[0]), b = scene.to_world(t.p[1]), c = scene.to_world(t.p[2]);
    const double area = norm(cross(sub(b, a), sub(c, a))) / 2;
    d.area += area;
    d.flat += area == 0;
  }
  return d;
}

void write_file(const std::string& path, const std::vector<Polygon>& polygons, bool ply) {
  size_t vertices = 0;
  for (const Polygon& p : polygons) vertices += p.positions.size();
  std::ofstream f(path);
  f.precision(17);
  if (ply) {
    f << "ply\nformat ascii 1.0\nelement vertex " << vertices
      << "\nproperty float x\nproperty float y\nproperty float z\nelement face " << polygons.size()
      << "\nproperty list uchar int vertex_indices\nend_header\n";
  } else {
    f << "OFF\n" << vertices << " " << polygons.size() << " 0\n";
  }
  for (const Polygon& p : polygons)
    for (const V3& q : p.positions) f << q[0] << " " << q[1] << " " << q[2] << "\n";
  size_t base = 0;
  for (const Polygon& p : polygons) {
    f << p.face.size();
    for (uint32_t v : p.face) f << " " << base + v;
    f << "\n";
    base += p.positions.size();
  }
}

class TriangulatedFile : public ::testing::TestWithParam<const char*> {};

TEST_P(TriangulatedFile, DecodedAreaIsTheNewellArea) {
  const std::string ext = GetParam();
  for (const FileCase& c : file_cases()) {
    std::vector<Polygon> polygons;
    double newell_area = 0;
    for (const Polygon& p : c.polygons) {
      polygons.push_back(to_float(p));
      newell_area += norm(newell(polygons.back())) / 2;
    }
    const std::string path = tmp_path(std::string("triangulation_") + c.name + "." + ext);
    write_file(path, polygons, ext == "ply");
    const compiler::SourceMesh mesh = compiler::import_mesh(path);
    const Decoded now = decode(compile_bytes(mesh, compiler::Mode::Float));
    EXPECT_NEAR(now.area / newell_area, 1.0, 1e-6) << c.name << "." << ext;
    EXPECT_EQ(now.flat, 0) << c.name << "." << ext;

    // The old fan over the same polygons, compiled the same way.
    compiler::SourceMesh fanned;
    for (const Polygon& p : polygons) {
      const uint32_t base = uint32_t(fanned.positions.size());
      fanned.positions.insert(fanned.positions.end(), p.positions.begin(), p.positions.end());
      for (const Tri& t : fan(p)) fanned.triangles.push_back({base + t[0], base + t[1], base + t[2]});
    }
    fanned.triangle_material.assign(fanned.triangles.size(), 0);
    fanned.material_count = 1;
    compiler::weld_positions(fanned);
    const Decoded before = decode(compile_bytes(fanned, compiler::Mode::Float));
    if (c.fan_is_wrong) {
      EXPECT_GT(std::fabs(before.area / newell_area - 1.0), 1e-3) << c.name << "." << ext;
    } else {
      EXPECT_NEAR(before.area / newell_area, 1.0, 1e-6) << c.name << "." << ext;
    }
    if (c.fan_is_flat) {
      EXPECT_GT(before.flat, 0) << c.name << "." << ext;
    }
    std::printf("%-15s %s: Newell area %.6g, decoded %.6g (ratio %.9f, %d flat), old fan %.6g "
                "(ratio %.4f, %d flat), %zu triangles\n", c.name, ext.c_str(), newell_area, now.area,
                now.area / newell_area, now.flat, before.area, before.area / newell_area, before.flat,
                mesh.triangles.size());
  }
}

INSTANTIATE_TEST_SUITE_P(OffAndPly, TriangulatedFile, ::testing::Values("off", "ply"));

// The polygons of an OFF file as it states them (CGAL's files: "OFF", counts, then numbers).
std::vector<Polygon> read_off_polygons(const std::string& path) {
  std::ifstream f(path);
  std::string magic;
  size_t vertices = 0, faces = 0, edges = 0;
  f >> magic >> vertices >> faces >> edges;
  std::vector<V3> positions(vertices);
  for (V3& p : positions) f >> p[0] >> p[1] >> p[2];
  std::vector<Polygon> polygons;
  for (size_t i = 0; i < faces && f; ++i) {
    size_t n = 0;
    f >> n;
    Polygon p;
    for (size_t k = 0; k < n; ++k) {
      uint32_t v = 0;
      f >> v;
      p.face.push_back(uint32_t(k));
      p.positions.push_back(positions.at(v));
    }
    polygons.push_back(std::move(p));
  }
  return polygons;
}

TEST(TriangulatedCgalMesh, ConcavePolygonsTileExactly) {
  // Meshes of CGAL's data set with concave faces: mpi.off, letters as polygons (the fan gave
  // 3.75 times the area on its worst face), corner_poly.off and double-torus-example.off.
  for (const char* name : {"mpi.off", "corner_poly.off", "double-torus-example.off"}) {
    const std::vector<Polygon> polygons = read_off_polygons(cgal_mesh(name));
    ASSERT_FALSE(polygons.empty()) << name;
    double newell_area = 0, fan_area = 0;
    for (const Polygon& p : polygons) {
      newell_area += norm(newell(p)) / 2;
      fan_area += area_ratio(p, fan(p)) * norm(newell(p)) / 2;
    }
    const double area = decode(compile_bytes(compiler::import_mesh(cgal_mesh(name)), compiler::Mode::Float)).area;
    EXPECT_NEAR(area / newell_area, 1.0, 1e-5) << name;
    EXPECT_GT(fan_area / newell_area - 1.0, 1e-4) << name;
    std::printf("%-26s Newell area %.6g, decoded %.6g (ratio %.7f), old fan %.6g (ratio %.4f)\n", name,
                newell_area, area, area / newell_area, fan_area, fan_area / newell_area);
  }
}

}  // namespace
}  // namespace qbvh16::test
