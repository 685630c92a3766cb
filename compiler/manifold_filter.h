// manifold_filter.h - which triangles may be handed to OpenMesh's half-edge structure.
//
// OpenMesh refuses a face that would make an edge non-manifold, but a face that makes a
// *vertex* non-manifold (two fans meeting at one vertex, common after welding coincident
// vertices or in CAD exports) can send its add_face into an assertion failure that aborts the
// process. So the quad pairing inserts only the faces this filter accepts: distinct corners,
// each directed edge used once, each edge by at most two faces, and around every vertex a
// single fan of faces connected through shared edges. The others stay lone triangles.
#pragma once

#include <cstdint>
#include <vector>

#include "import/source_mesh.h"

namespace qbvh16::compiler {

// One flag per triangle: 1 = may be inserted. Deterministic (earlier triangles win).
std::vector<uint8_t> manifold_triangles(const SourceMesh& mesh);

}  // namespace qbvh16::compiler
