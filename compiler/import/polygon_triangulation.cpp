// polygon_triangulation.cpp - the rules of polygon_triangulation.h.
//
// CGAL's headers are heavy; they stay in this one file. Every predicate runs on the kernel with
// exact predicates (Epick), over the input doubles themselves, so "convex", "crossing" and
// "inside" are decided exactly, however thin a sliver is.

#include "polygon_triangulation.h"

#include <CGAL/Constrained_Delaunay_triangulation_2.h>
#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Polygon_mesh_processing/triangulate_hole.h>
#include <CGAL/Triangulation_face_base_with_info_2.h>
#include <CGAL/Triangulation_vertex_base_with_info_2.h>
#include <CGAL/utility.h>

#include <climits>
#include <cmath>
#include <cstddef>
#include <iterator>
#include <unordered_map>

namespace qbvh16::compiler::detail {
namespace {

using Kernel = CGAL::Exact_predicates_inexact_constructions_kernel;
using Point2 = Kernel::Point_2;
using Point3 = Kernel::Point_3;
using Vec3 = std::array<double, 3>;
using Triangles = std::vector<std::array<uint32_t, 3>>;

// --- the plane of the polygon ---------------------------------------------------------------------

// Newell's normal: twice the polygon's vector area, exact in direction for planar polygons
// and the best-fit normal for the others. Taken relative to the first corner: the same vector
// mathematically, with less cancellation for a polygon far from the origin.
Vec3 newell_normal(const std::vector<Vec3>& positions, const std::vector<uint32_t>& face) {
  const Vec3& o = positions[face[0]];
  Vec3 n{0.0, 0.0, 0.0};
  for (size_t i = 0; i < face.size(); ++i) {
    const Vec3& p = positions[face[i]];
    const Vec3& q = positions[face[(i + 1) % face.size()]];
    const Vec3 a{p[0] - o[0], p[1] - o[1], p[2] - o[2]};
    const Vec3 b{q[0] - o[0], q[1] - o[1], q[2] - o[2]};
    n[0] += a[1] * b[2] - a[2] * b[1];
    n[1] += a[2] * b[0] - a[0] * b[2];
    n[2] += a[0] * b[1] - a[1] * b[0];
  }
  return n;
}

// The two coordinates kept by the projection that drops the normal's dominant axis, ordered so
// that the polygon turns counter-clockwise in (u, v) when its winding agrees with the normal.
struct Projection {
  int u, v;
  Point2 operator()(const Vec3& p) const { return Point2(p[u], p[v]); }
};

Projection dominant_projection(const Vec3& normal) {
  int k = 0;  // ties go to the lower axis, so the choice is deterministic
  for (int a = 1; a < 3; ++a)
    if (std::fabs(normal[a]) > std::fabs(normal[k])) k = a;
  // (k+1, k+2) is the right-handed pair: its 2D signed area is normal[k] / 2.
  if (normal[k] >= 0) return {(k + 1) % 3, (k + 2) % 3};
  return {(k + 2) % 3, (k + 1) % 3};
}

std::vector<Point2> project(const std::vector<Vec3>& positions, const std::vector<uint32_t>& face,
                            const Projection& projection) {
  std::vector<Point2> points;
  points.reserve(face.size());
  for (uint32_t index : face) points.push_back(projection(positions[index]));
  return points;
}

// --- rule 2: strictly convex polygons keep the fan -------------------------------------------------

// Every corner turns the same way, strictly, and the edges wind around once: then the polygon
// is strictly convex. Winding once is what tells a pentagram (all turns left, but twice around)
// apart: the edge direction rotates monotonically, and its u component changes sign exactly
// twice per turn around.
bool strictly_convex(const std::vector<Point2>& p) {
  const size_t n = p.size();
  const CGAL::Orientation turn = CGAL::orientation(p[n - 1], p[0], p[1]);
  if (turn == CGAL::COLLINEAR) return false;
  int last_sign = 0, first_sign = 0, sign_changes = 0;
  for (size_t i = 0; i < n; ++i) {
    const Point2& a = p[i];
    const Point2& b = p[(i + 1) % n];
    if (CGAL::orientation(a, b, p[(i + 2) % n]) != turn) return false;
    const int sign = (b.x() > a.x()) - (b.x() < a.x());
    if (sign == 0) continue;
    if (first_sign == 0) first_sign = sign;
    if (last_sign != 0 && sign != last_sign) ++sign_changes;
    last_sign = sign;
  }
  if (last_sign != first_sign) ++sign_changes;  // the wrap-around from the last edge to the first
  return sign_changes == 2;
}

void append_fan(const std::vector<uint32_t>& face, Triangles& out) {
  for (size_t i = 1; i + 1 < face.size(); ++i) out.push_back({face[0], face[i], face[i + 1]});
}

// A quad that is not strictly convex (one reflex corner, the commonest concave face) needs no
// triangulation machinery: a diagonal splits it exactly when its two triangles turn the same
// way, strictly, for then the other two corners lie on opposite sides of it. Diagonal 0-2 first,
// which is the fan; false if neither works (a collinear or repeated corner, a bow tie).
bool split_quad(const std::vector<uint32_t>& face, const std::vector<Point2>& p, Triangles& out) {
  const CGAL::Orientation a = CGAL::orientation(p[0], p[1], p[2]);
  if (a != CGAL::COLLINEAR && CGAL::orientation(p[0], p[2], p[3]) == a) {
    append_fan(face, out);
    return true;
  }
  const CGAL::Orientation b = CGAL::orientation(p[0], p[1], p[3]);
  if (b != CGAL::COLLINEAR && CGAL::orientation(p[1], p[2], p[3]) == b) {
    out.push_back({face[0], face[1], face[3]});
    out.push_back({face[1], face[2], face[3]});
    return true;
  }
  return false;
}

// --- rule 3: a constrained Delaunay triangulation of the projection -------------------------------

// A triangulation vertex remembers the first corner (position in `face`) that landed on it;
// later corners at the same 2D point are the same vertex (a bridge's repeated index).
struct CornerInfo {
  int corner = -1;
};
// A triangle remembers how many times the polygon winds around it.
struct WindingInfo {
  int winding = INT_MIN;  // not reached yet
};
using Vb = CGAL::Triangulation_vertex_base_with_info_2<CornerInfo, Kernel>;
using Fb = CGAL::Triangulation_face_base_with_info_2<WindingInfo, Kernel,
                                                     CGAL::Constrained_triangulation_face_base_2<Kernel>>;
using Tds = CGAL::Triangulation_data_structure_2<Vb, Fb>;
// Crossing edges would need new vertices (constructions): CGAL throws instead, which is how a
// projection that is not weakly simple is detected.
using Cdt = CGAL::Constrained_Delaunay_triangulation_2<
    Kernel, Tds, CGAL::No_constraint_intersection_requiring_constructions_tag>;
using VertexHandle = Cdt::Vertex_handle;
using FaceHandle = Cdt::Face_handle;

// How many times the polygon walks each triangulation edge, per direction: the winding number
// steps by the net count when a path crosses the edge.
class EdgeCounts {
 public:
  void add(VertexHandle from, VertexHandle to) { ++counts_[key(from, to)]; }
  // Net number of polygon edges along from -> to (minus those along to -> from).
  int net(VertexHandle from, VertexHandle to) const { return get(key(from, to)) - get(key(to, from)); }

 private:
  static uint64_t key(VertexHandle from, VertexHandle to) {
    return uint64_t(uint32_t(from->info().corner)) << 32 | uint32_t(to->info().corner);
  }
  int get(uint64_t k) const {
    const auto it = counts_.find(k);
    return it == counts_.end() ? 0 : it->second;
  }
  std::unordered_map<uint64_t, int> counts_;  // looked up only, never iterated: deterministic
};

// Inserts the corners; false if two corners with different 3D positions project onto one point
// (a face folded over itself, which the projection cannot represent).
bool insert_corners(Cdt& cdt, const std::vector<Vec3>& positions, const std::vector<uint32_t>& face,
                    const std::vector<Point2>& points, std::vector<VertexHandle>& handles) {
  handles.resize(face.size());
  FaceHandle hint;
  for (size_t i = 0; i < face.size(); ++i) {
    const VertexHandle vh = cdt.insert(points[i], hint);
    if (vh->info().corner < 0) {
      vh->info().corner = int(i);
    } else if (positions[face[size_t(vh->info().corner)]] != positions[face[i]]) {
      return false;
    }
    handles[i] = vh;
    hint = vh->face();
  }
  return true;
}

// The polygon's edges become constraints (CGAL splits one at every corner that lies on it); each
// is then walked along the triangulation to count how often the polygon runs along each piece.
// False if a walk loses its way, which the constraints rule out; checked all the same, so that no
// input can make the walk run forever.
bool insert_edges(Cdt& cdt, const std::vector<VertexHandle>& handles, EdgeCounts& counts) {
  const size_t n = handles.size();
  for (size_t i = 0; i < n; ++i) {
    const VertexHandle a = handles[i], b = handles[(i + 1) % n];
    if (a != b) cdt.insert_constraint(a, b);
  }
  for (size_t i = 0; i < n; ++i) {
    const VertexHandle b = handles[(i + 1) % n];
    for (VertexHandle at = handles[i]; at != b;) {
      // The next vertex on the segment [at, b]: the constraint guarantees an edge to it.
      VertexHandle next;
      Cdt::Vertex_circulator c = cdt.incident_vertices(at), end = c;
      do {
        if (cdt.is_infinite(c)) continue;
        if (VertexHandle(c) == b ||
            (CGAL::orientation(at->point(), c->point(), b->point()) == CGAL::COLLINEAR &&
             CGAL::collinear_are_strictly_ordered_along_line(at->point(), c->point(), b->point()))) {
          next = c;
          break;
        }
      } while (++c != end);
      if (next == VertexHandle()) return false;
      counts.add(at, next);
      at = next;
    }
  }
  return true;
}

// Winding numbers of every triangle, by a walk from the outside (winding 0) across the edges:
// crossing a polygon edge from its left to its right lowers the winding by one.
void assign_windings(const Cdt& cdt, const EdgeCounts& counts) {
  std::vector<FaceHandle> stack{cdt.infinite_face()};
  cdt.infinite_face()->info().winding = 0;
  while (!stack.empty()) {
    const FaceHandle f = stack.back();
    stack.pop_back();
    for (int i = 0; i < 3; ++i) {
      const FaceHandle g = f->neighbor(i);
      if (g->info().winding != INT_MIN) continue;
      // f lies to the left of its edge from vertex ccw(i) to vertex cw(i).
      const VertexHandle from = f->vertex(Cdt::ccw(i)), to = f->vertex(Cdt::cw(i));
      const bool polygon_edge = f->is_constrained(i) && !cdt.is_infinite(from) && !cdt.is_infinite(to);
      g->info().winding = f->info().winding - (polygon_edge ? counts.net(from, to) : 0);
      stack.push_back(g);
    }
  }
}

// Rule 3; false (with nothing appended) where it does not apply.
bool triangulate_projection(const std::vector<Vec3>& positions, const std::vector<uint32_t>& face,
                            const std::vector<Point2>& points, Triangles& out) {
  Cdt cdt;
  std::vector<VertexHandle> handles;
  EdgeCounts counts;
  try {
    if (!insert_corners(cdt, positions, face, points, handles)) return false;
    if (cdt.dimension() != 2) return false;  // all corners on one line
    if (!insert_edges(cdt, handles, counts)) return false;
  } catch (const Cdt::Intersection_of_constraints_exception&) {
    return false;  // two edges cross in the projection
  }
  assign_windings(cdt, counts);

  // A weakly simple polygon winds around each point of its interior once, and the same way:
  // +1 if the projection kept its turning direction, -1 if rounding of the normal's dominant
  // component flipped it (only possible for polygons of next to no area).
  int inside = 0;
  for (FaceHandle f : cdt.finite_face_handles()) {
    const int w = f->info().winding;
    if (w == 0) continue;
    if (inside == 0 && (w == 1 || w == -1)) inside = w;
    if (w != inside) return false;  // winds twice, or both ways (a figure eight)
  }
  if (inside == 0) return false;  // encloses nothing
  for (FaceHandle f : cdt.finite_face_handles()) {
    if (f->info().winding != inside) continue;
    const uint32_t a = face[size_t(f->vertex(0)->info().corner)];
    const uint32_t b = face[size_t(f->vertex(1)->info().corner)];
    const uint32_t c = face[size_t(f->vertex(2)->info().corner)];
    // Triangulation faces are counter-clockwise in (u, v); the polygon's winding decides.
    out.push_back(inside > 0 ? std::array<uint32_t, 3>{a, b, c} : std::array<uint32_t, 3>{a, c, b});
  }
  return true;
}

// --- rule 4: in 3D -------------------------------------------------------------------------------

// Up to this many corners, the triangulation of least total area by dynamic programming over
// the polygon's chords (cubic in the corners: about 40k triangle areas, 0.2 ms, at the limit).
// Beyond it, CGAL's hole filling restricted to the faces of the corners' 3D Delaunay
// triangulation (not cubic: 80 ms for 4000 corners); beyond kMaxHoleFillCorners nothing is
// tried. Bounds, so that a hostile file of many such faces costs time in proportion to its size.
constexpr size_t kMaxLeastAreaCorners = 64;
constexpr size_t kMaxHoleFillCorners = 4000;

double triangle_area(const Vec3& a, const Vec3& b, const Vec3& c) {
  const Vec3 u{b[0] - a[0], b[1] - a[1], b[2] - a[2]};
  const Vec3 v{c[0] - a[0], c[1] - a[1], c[2] - a[2]};
  const Vec3 n{u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]};
  return 0.5 * std::sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
}

// The least-area triangulation (Klincsek's algorithm): the best split of the chain of corners
// i..k is a triangle (i, j, k) plus the best splits of i..j and j..k. Triangles keep the
// polygon's corner order (i < j < k), hence its winding; ties go to the lowest j.
void triangulate_least_area(const std::vector<Vec3>& positions, const std::vector<uint32_t>& face,
                            Triangles& out) {
  const size_t n = face.size();
  std::vector<double> cost(n * n, 0.0);  // cost[i * n + k]: least area of the chain i..k
  std::vector<uint32_t> apex(n * n, 0);
  for (size_t length = 2; length < n; ++length) {
    for (size_t i = 0; i + length < n; ++i) {
      const size_t k = i + length;
      double best = HUGE_VAL;
      for (size_t j = i + 1; j < k; ++j) {
        const double c = cost[i * n + j] + cost[j * n + k] +
                         triangle_area(positions[face[i]], positions[face[j]], positions[face[k]]);
        if (c < best) best = c, apex[i * n + k] = uint32_t(j);
      }
      cost[i * n + k] = best;
    }
  }
  std::vector<std::pair<size_t, size_t>> chains{{0, n - 1}};
  while (!chains.empty()) {
    const auto [i, k] = chains.back();
    chains.pop_back();
    if (k - i < 2) continue;
    const size_t j = apex[i * n + k];
    out.push_back({face[i], face[j], face[k]});
    chains.push_back({j, k});
    chains.push_back({i, j});
  }
}

// Beyond kMaxLeastAreaCorners; false (with nothing appended) where it finds no triangulation.
bool triangulate_hole_filling(const std::vector<Vec3>& positions, const std::vector<uint32_t>& face,
                              Triangles& out) {
  const size_t n = face.size();
  std::vector<Point3> polyline;
  polyline.reserve(n);
  for (uint32_t index : face) {
    const Vec3& p = positions[index];
    polyline.emplace_back(p[0], p[1], p[2]);
  }
  std::vector<CGAL::Triple<int, int, int>> patch;
  try {
    CGAL::Polygon_mesh_processing::triangulate_hole_polyline(
        polyline, std::back_inserter(patch), CGAL::parameters::do_not_use_cubic_algorithm(true));
  } catch (...) {
    return false;  // a CGAL precondition on a degenerate polyline (checked builds only)
  }
  // A triangulation of an n-gon without new vertices has n - 2 triangles; anything else is a
  // partial patch. Each triangle (i, j, k) has i < j < k, the polygon's own winding.
  if (patch.size() != n - 2) return false;
  for (const auto& t : patch) out.push_back({face[size_t(t.first)], face[size_t(t.second)], face[size_t(t.third)]});
  return true;
}

// Rule 4; false (with nothing appended) where it does not apply.
bool triangulate_in_3d(const std::vector<Vec3>& positions, const std::vector<uint32_t>& face,
                       Triangles& out) {
  if (face.size() <= kMaxLeastAreaCorners) {
    triangulate_least_area(positions, face, out);
    return true;
  }
  return face.size() <= kMaxHoleFillCorners && triangulate_hole_filling(positions, face, out);
}

bool all_collinear(const std::vector<Vec3>& positions, const std::vector<uint32_t>& face) {
  const Point3 a(positions[face[0]][0], positions[face[0]][1], positions[face[0]][2]);
  size_t far = 1;  // a corner apart from the first, if any
  while (far < face.size() && positions[face[far]] == positions[face[0]]) ++far;
  if (far == face.size()) return true;
  const Point3 b(positions[face[far]][0], positions[face[far]][1], positions[face[far]][2]);
  for (size_t i = far + 1; i < face.size(); ++i) {
    const Vec3& p = positions[face[i]];
    if (!CGAL::collinear(a, b, Point3(p[0], p[1], p[2]))) return false;
  }
  return true;
}

bool all_finite(const std::vector<Vec3>& positions, const std::vector<uint32_t>& face) {
  for (uint32_t index : face)
    for (double c : positions[index])
      if (!std::isfinite(c)) return false;
  return true;
}

}  // namespace

void triangulate_polygon(const std::vector<Vec3>& positions, const std::vector<uint32_t>& face,
                         Triangles& out) {
  if (face.size() == 3) {
    out.push_back({face[0], face[1], face[2]});
    return;
  }
  // The importers reject non-finite coordinates after triangulation (import.cpp); until then
  // such a polygon must not reach the exact predicates, which cannot take them.
  if (!all_finite(positions, face)) return append_fan(face, out);
  const Vec3 normal = newell_normal(positions, face);
  const bool has_normal = normal[0] != 0 || normal[1] != 0 || normal[2] != 0;
  if (has_normal) {
    const std::vector<Point2> points = project(positions, face, dominant_projection(normal));
    if (strictly_convex(points)) return append_fan(face, out);
    if (face.size() == 4 && split_quad(face, points, out)) return;
    if (triangulate_projection(positions, face, points, out)) return;
  }
  if (all_collinear(positions, face)) return append_fan(face, out);
  if (triangulate_in_3d(positions, face, out)) return;
  append_fan(face, out);
}

}  // namespace qbvh16::compiler::detail
