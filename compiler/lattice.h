// lattice.h - watertight mode's vertex encoding: one global lattice, a power-of-two step per
// leaf, and vertices snapped so that every leaf holding one computes the same lattice point.
//
// Paper mode quantizes each leaf in its own cube, so a vertex shared by two leaves decodes to
// two different points and a crack can open between them. Here every vertex is first put on
// one global integer lattice; a leaf stores offsets on a coarser step of 2^shift cells from a
// base point on that step; and a vertex held by leaves of different shifts is snapped to the
// coarsest of them, which every one of those leaves can express exactly. The same lattice
// point decodes to the same float triple (decode.h), so shared vertices are bit-identical.
#pragma once

#include <array>
#include <cstdint>
#include <vector>

#include "import/source_mesh.h"
#include "qbvh16/detail/format.h"
#include "quads.h"
#include "sah_builder.h"

namespace qbvh16::compiler {

struct LatticePlan {
  VertexLattice lattice{};
  std::vector<std::array<int32_t, 3>> point;  // per source vertex: its snapped lattice point
  std::vector<LeafDecodeLattice> leaves;       // per leaf, in the order of `leaf_nodes`
  std::vector<uint8_t> precise;                // per leaf: 32-bit offsets (error budget)
};

// Largest leaf shift whose snapping error, sqrt(3)/2 * 2^shift lattice cells, stays within
// max_error (units of the mesh; to_world converts them for the message) on the lattice of this
// mesh; throws WriteError-free
// std::invalid_argument when even the lattice cell is too coarse for the budget.
uint32_t shift_for_error(const SourceMesh& mesh, double max_error, double to_world = 1.0);

// leaf_nodes: the BVH's leaf nodes in file order. A leaf that would need a step above
// max_shift keeps the step 2^max_shift and stores 32-bit offsets (a "precise" leaf), so that no vertex
// is snapped coarser than max_shift: that is how an error budget is met. No leaf takes a step
// finer than 2^min(min_shift, max_shift).
LatticePlan plan_lattice(const SourceMesh& mesh, const std::vector<SourcePrimitive>& primitives, const Bvh& bvh,
                         const std::vector<uint32_t>& leaf_nodes, uint32_t max_shift = kMaxLatticeShift,
                         unsigned threads = 1, uint32_t min_shift = 0);

}  // namespace qbvh16::compiler
