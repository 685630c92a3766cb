// quads.cpp - greedy smallest-perimeter pairing over OpenMesh's half-edge connectivity.
#include "quads.h"

#include "manifold_filter.h"

// GCC 12 at -O3 takes OpenMesh's default-constructed point property (PropertyT::push_back, an
// uninitialized VectorT by design) for a use of uninitialized memory; it is never read here.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#include <OpenMesh/Core/Mesh/TriMesh_ArrayKernelT.hh>
#pragma GCC diagnostic pop
#include <algorithm>
#include <cmath>

namespace qbvh16::compiler {
namespace {

struct MeshTraits : OpenMesh::DefaultTraits {
  // Positions are only needed as connectivity keys here; lengths come from SourceMesh.
  VertexAttributes(OpenMesh::Attributes::None);
  FaceAttributes(OpenMesh::Attributes::None);
  EdgeAttributes(OpenMesh::Attributes::None);
  HalfedgeAttributes(OpenMesh::Attributes::PrevHalfedge);
};
using TriMesh = OpenMesh::TriMesh_ArrayKernelT<MeshTraits>;

double distance(const std::array<double, 3>& a, const std::array<double, 3>& b) {
  const double dx = a[0] - b[0], dy = a[1] - b[1], dz = a[2] - b[2];
  return std::sqrt(dx * dx + dy * dy + dz * dz);
}

struct Candidate {
  double perimeter;
  uint32_t edge;  // OpenMesh edge index: breaks ties so the result is reproducible
};

SourcePrimitive lone(const SourceMesh& mesh, uint32_t t) {
  const auto& v = mesh.triangles[t];
  return SourcePrimitive{{v[0], v[1], v[2], v[2]}, {t, kNoTriangle}, mesh.triangle_material[t]};
}

}  // namespace

QuadPairing lone_triangles(const SourceMesh& mesh) {
  QuadPairing out;
  out.primitives.reserve(mesh.triangles.size());
  for (uint32_t t = 0; t < mesh.triangles.size(); ++t) out.primitives.push_back(lone(mesh, t));
  out.lone_triangles = mesh.triangles.size();
  return out;
}

QuadPairing pair_triangles(const SourceMesh& mesh) {
  const uint32_t n = uint32_t(mesh.triangles.size());
  TriMesh tm;
  tm.reserve(mesh.positions.size(), 3 * mesh.triangles.size() / 2, mesh.triangles.size());
  std::vector<TriMesh::VertexHandle> vh(mesh.positions.size());
  for (size_t i = 0; i < mesh.positions.size(); ++i) vh[i] = tm.add_vertex(TriMesh::Point(0, 0, 0));

  // Only a manifold subset goes into OpenMesh (manifold_filter.h says why); OpenMesh may still
  // refuse a face, which then stays alone too.
  const std::vector<uint8_t> insertable = manifold_triangles(mesh);
  std::vector<uint32_t> triangle_of_face;
  triangle_of_face.reserve(n);
  std::vector<uint8_t> in_mesh(n, 0);
  {
    // OpenMesh prints a warning per refused face; they are counted instead.
    omerr().disable();
    for (uint32_t t = 0; t < n; ++t) {
      if (!insertable[t]) continue;
      const auto& v = mesh.triangles[t];
      const TriMesh::FaceHandle f = tm.add_face(vh[v[0]], vh[v[1]], vh[v[2]]);
      if (f.is_valid()) {
        triangle_of_face.push_back(t);
        in_mesh[t] = 1;
      }
    }
    omerr().enable();
  }

  std::vector<Candidate> candidates;
  candidates.reserve(tm.n_edges());
  for (const auto e : tm.edges()) {
    if (e.is_boundary()) continue;
    const auto h0 = e.h0(), h1 = e.h1();
    const uint32_t t0 = triangle_of_face[h0.face().idx()], t1 = triangle_of_face[h1.face().idx()];
    if (mesh.triangle_material[t0] != mesh.triangle_material[t1]) continue;
    const auto& p0 = mesh.positions[h0.next().to().idx()];
    const auto& p1 = mesh.positions[h1.next().to().idx()];
    const auto& a = mesh.positions[h0.from().idx()];
    const auto& b = mesh.positions[h0.to().idx()];
    // The quad's outline: the four edges other than the shared diagonal a-b.
    const double perimeter = distance(a, p0) + distance(p0, b) + distance(b, p1) + distance(p1, a);
    candidates.push_back(Candidate{perimeter, uint32_t(e.idx())});
  }
  std::sort(candidates.begin(), candidates.end(), [](const Candidate& x, const Candidate& y) {
    return x.perimeter < y.perimeter || (x.perimeter == y.perimeter && x.edge < y.edge);
  });

  // Greedy matching, smallest perimeter first.
  std::vector<uint32_t> partner(n, kNoTriangle);
  for (const Candidate& c : candidates) {
    const auto e = tm.edge_handle(int(c.edge));
    const uint32_t t0 = triangle_of_face[tm.face_handle(tm.halfedge_handle(e, 0)).idx()];
    const uint32_t t1 = triangle_of_face[tm.face_handle(tm.halfedge_handle(e, 1)).idx()];
    if (partner[t0] != kNoTriangle || partner[t1] != kNoTriangle) continue;
    partner[t0] = t1;
    partner[t1] = t0;
  }

  // Greedy leaves lone triangles (about 5% on CGAL's meshes) that augmenting paths can still
  // pair: from a lone t, an alternating path t - a = b - c = d - ... - u (- shared edge, =
  // quad) that ends at another lone u; re-pairing along it (t = a, b = c, ..., . = u) adds one
  // quad and keeps every other triangle paired. Each lone triangle, in index order, gets one
  // breadth-first search bounded by kSearchLimit triangles, so the pass is linear in the mesh
  // and deterministic. Without blossom contraction a search can miss a path (odd cycles of the
  // dual graph), never take an invalid one: every triangle enters the search tree once.
  // Perimeter order keeps its say for the triangles no path passes through.
  std::vector<TriMesh::FaceHandle> face_of_triangle(n);
  for (const auto f : tm.faces()) face_of_triangle[triangle_of_face[f.idx()]] = f;
  // Each triangle's neighbours of its material, in the face's half-edge order, gathered once:
  // the searches below visit a triangle many times, and three indices in one array are what
  // they need of OpenMesh's structure (reading it there was most of the pass's time).
  std::vector<std::array<uint32_t, 3>> neighbours(n, {kNoTriangle, kNoTriangle, kNoTriangle});
  for (const auto f : tm.faces()) {
    const uint32_t t = triangle_of_face[f.idx()];
    int k = 0;
    for (const auto h : tm.fh_range(f)) {
      const auto g = tm.opposite_halfedge_handle(h);
      const uint32_t u = tm.is_boundary(g) ? kNoTriangle : triangle_of_face[tm.face_handle(g).idx()];
      neighbours[t][k++] = u != kNoTriangle && mesh.triangle_material[u] == mesh.triangle_material[t] ? u : kNoTriangle;
    }
  }
  constexpr size_t kSearchLimit = 512;
  std::vector<uint32_t> seen_in(n, kNoTriangle);  // the search (its root) that reached a triangle
  std::vector<uint32_t> reached_from(n);          // a's outer triangle on the path (t, b, d, ...)
  std::vector<uint32_t> frontier;                 // outer triangles: the root and partners
  for (uint32_t t = 0; t < n; ++t) {
    if (!in_mesh[t] || partner[t] != kNoTriangle) continue;
    frontier.assign(1, t);
    seen_in[t] = t;
    uint32_t end = kNoTriangle;  // the lone triangle that the path found ends at
    for (size_t next = 0; next < frontier.size() && end == kNoTriangle && frontier.size() < kSearchLimit; ++next) {
      const uint32_t outer = frontier[next];
      for (const uint32_t a : neighbours[outer]) {
        if (a == kNoTriangle || seen_in[a] == t) continue;
        seen_in[a] = t;
        reached_from[a] = outer;
        const uint32_t b = partner[a];
        if (b == kNoTriangle) {  // a is lone: the path ends here
          end = a;
          break;
        }
        if (seen_in[b] == t) continue;
        seen_in[b] = t;
        frontier.push_back(b);
      }
    }
    // Re-pair along the path, from its end back to t: a takes its outer, whose old partner
    // (the next a towards t) does the same, until the root.
    for (uint32_t a = end; a != kNoTriangle;) {
      const uint32_t outer = reached_from[a];
      const uint32_t previous = outer == t ? kNoTriangle : partner[outer];
      partner[a] = outer;
      partner[outer] = a;
      a = previous;
    }
  }

  QuadPairing out;
  for (uint32_t t0 = 0; t0 < n; ++t0) {
    const uint32_t t1 = partner[t0];
    if (t1 == kNoTriangle) {
      out.primitives.push_back(lone(mesh, t0));
      ++out.lone_triangles;
      if (!in_mesh[t0]) ++out.unpairable_triangles;
      continue;
    }
    if (t1 < t0) continue;  // emitted with its partner
    // The half-edge s0 -> s1 of t0 whose twin lies in t1. Triangle t0 is (s0, s1, o0) and t1 is
    // (s1, s0, o1); the quad (s1, o0, s0, o1) gives back both with their winding:
    // (v0, v1, v2) = t0 and (v0, v2, v3) = t1.
    for (const auto h0 : tm.fh_range(face_of_triangle[t0])) {
      const auto h1 = tm.opposite_halfedge_handle(h0);
      if (tm.is_boundary(h1) || triangle_of_face[tm.face_handle(h1).idx()] != t1) continue;
      const uint32_t s0 = uint32_t(tm.from_vertex_handle(h0).idx());
      const uint32_t s1 = uint32_t(tm.to_vertex_handle(h0).idx());
      const uint32_t o0 = uint32_t(tm.to_vertex_handle(tm.next_halfedge_handle(h0)).idx());
      const uint32_t o1 = uint32_t(tm.to_vertex_handle(tm.next_halfedge_handle(h1)).idx());
      out.primitives.push_back(SourcePrimitive{{s1, o0, s0, o1}, {t0, t1}, mesh.triangle_material[t0]});
      ++out.quads;
      break;
    }
  }
  return out;
}

}  // namespace qbvh16::compiler
