// polygon_triangulation.h - split a mesh file's polygon into triangles that tile it.
//
// OBJ, PLY and OFF faces may have any number of corners and need not be convex: an L-shape, a
// letter outline from a CAD or text export, a ring written as one face whose bridge edge is
// walked twice. A fan around the first corner is exact only for convex polygons; for the
// others it covers area outside the polygon (many times the polygon's own area on a comb).
#pragma once

#include <array>
#include <cstdint>
#include <vector>

namespace qbvh16::compiler::detail {

// Appends to `out` triangles (indices into positions) that tile the polygon `face` exactly.
//
// `face` holds indices into `positions`, already range-checked, at least 3 of them; a triangle
// is appended as is. No vertex is ever added, and every triangle keeps the winding of the
// source (its normal points along the polygon's Newell normal). The rules, in order:
//  1. The polygon is projected onto the coordinate plane that drops the dominant axis of its
//     Newell normal, so that the 2D coordinates are the input doubles unchanged and the exact
//     orientation predicates decide every question below exactly.
//  2. Strictly convex in that projection: the fan (face[0], face[i], face[i+1]), the same
//     triangles as a plain fan always gave (convex quads pair and compile as before). A quad
//     with one reflex corner: the diagonal that splits it into two triangles turned the same
//     way (0-2, the fan, where that works).
//  3. Otherwise, if the projection is a weakly simple polygon (edges may touch, overlap or be
//     walked twice, as a bridge to a hole is, but never cross): a constrained Delaunay
//     triangulation of the projected corners and edges, keeping the triangles the polygon
//     winds around once. Collinear runs and slivers tile exactly; none of the triangles has
//     zero area unless the polygon itself has none.
//  4. Otherwise (a non-planar face whose projection folds over itself, two corners above one
//     another, a polygon that winds twice or both ways): in 3D, the triangulation of least
//     total area (exact search, up to 64 corners), or beyond that CGAL's hole filling over
//     the corners' 3D Delaunay faces (least worst dihedral angle, then area; up to 4000).
//  5. All corners collinear (no area at all), or rule 4 found nothing: the fan. For collinear
//     corners its triangles have zero area, so the surface area stays right and the compiler
//     sees the degenerate triangles as it sees any other. (Also the fan, untouched, for a
//     corner with a non-finite coordinate, which import_mesh then reports.)
// Deterministic: the same polygon always gives the same triangles in the same order.
void triangulate_polygon(const std::vector<std::array<double, 3>>& positions,
                         const std::vector<uint32_t>& face,
                         std::vector<std::array<uint32_t, 3>>& out);

}  // namespace qbvh16::compiler::detail
