// quantize.h - from a built BVH to the file's node pairs, leaves and primitives.
//
// Watertight mode does the same with vertices on one global lattice (lattice.h). Paper mode
// quantizes each leaf's vertices to 16 bits in the leaf's bounding cube
// (vertex = centre + q * scale), then derives every node box from the *decoded* vertices and
// rounds it outward onto the global 16-bit grid, so boxes are conservative for exactly the
// geometry the runtimes intersect. Float mode stores vertices rounded to float.
#pragma once

#include "encoded_scene.h"
#include "import/source_mesh.h"
#include "progress.h"
#include "quads.h"
#include "sah_builder.h"
#include "wide_collapse.h"

namespace qbvh16::compiler {

struct QuantizeOptions {
  Mode mode = Mode::Paper;
  unsigned threads = 1;
  bool keep_ids = false;                       // also fill EncodedScene::source_triangle_ids
  // Materials per triangle (EncodedScene::triangle_materials), not per primitive: for clustered
  // leaves, whose quads may join two materials.
  bool triangle_materials = false;
  uint32_t max_lattice_shift = kMaxLatticeShift;  // watertight: coarser leaves go precise
  // Watertight: the finest step a leaf takes (2^min_lattice_shift cells), even where 16-bit
  // offsets could hold a finer one. Clustered leaves under an error budget take the budget's
  // step everywhere: their fields widen as they need, so a finer step only costs bits.
  uint32_t min_lattice_shift = 0;
  Progress* progress = nullptr;  // advanced to its total pass by pass (the primitives)
};

struct QuantizeReport {
  double max_vertex_error = 0;  // largest distance between a source and a decoded vertex
  double sah_cost = 0;          // SAH of the written tree, decoded boxes, relative to the root
  uint64_t precise_leaves = 0;  // watertight leaves stored with 32-bit offsets (error budget)
};

// The scene bounds (EncodedScene::scene_min/max, world space) are the caller's to fill: the mesh
// here may be in a scene frame's local space.
EncodedScene quantize(const SourceMesh& mesh, const QuadPairing& primitives, const Bvh& bvh,
                      const QuantizeOptions& options, QuantizeReport* report);

// Watertight mode with wide nodes (format 1.3): the tree of `wide` written as WideNodeQ8, each
// node's leaf children sharing one leaf of the file (its group, encoded as any watertight leaf),
// child boxes those of the decoded geometry, rounded outward in the node's frame.
EncodedScene quantize_wide(const SourceMesh& mesh, const QuadPairing& primitives, const WideTree& wide,
                           const QuantizeOptions& options, QuantizeReport* report);

// The smallest q in [0, kQuantizedBoxMax] with decode(q) >= x, and the largest with
// decode(q) <= x: the outward rounding of a box's hi and lo. Exposed for tests.
uint16_t quantize_box_hi(float origin, float step, float x);
uint16_t quantize_box_lo(float origin, float step, float x);

}  // namespace qbvh16::compiler
