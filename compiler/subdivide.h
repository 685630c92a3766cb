// subdivide.h - the deterministic scene generator for large tests and benchmarks: midpoint
// subdivision of a real mesh. Each level splits every triangle into four at its edge midpoints
// (the shape is unchanged, the triangle count grows by 4), so CGAL's 50k-triangle armadillo
// becomes 3.3M triangles at level 3 and 13.3M at level 4, with the connectivity of a real mesh.
#pragma once

#include "import/source_mesh.h"

namespace qbvh16::compiler {

// Throws std::invalid_argument when the result would exceed 2^32 - 1 vertices or triangles.
// The result is the same for every thread count.
void subdivide(SourceMesh& mesh, unsigned levels, unsigned threads = 1);

}  // namespace qbvh16::compiler
