// side_by_side.h - the "all together" scene generator: several models placed side by side in one
// flattened mesh, as the paper's largest test scene (its "all together" row of Table 1).
//
// Each model is scaled uniformly so that its largest extent is 1 (CGAL's meshes range from 0.15
// to 150 units, and a side-by-side scene of them should show them all), then laid out along +x
// in input order, centred on y = z = 0, with a gap of 0.1 between neighbours. Material ids are
// kept as they are, so one-material models share material 0 and the file needs no MaterialIds
// section. Deterministic: the same inputs give the same mesh.
#pragma once

#include <vector>

#include "import/source_mesh.h"

namespace qbvh16::compiler {

// Throws std::invalid_argument when the result would exceed 2^32 - 1 vertices or triangles.
SourceMesh side_by_side(const std::vector<SourceMesh>& models);

}  // namespace qbvh16::compiler
