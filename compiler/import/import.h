// import.h - read a scene file into a SourceMesh.
#pragma once

#include <string>
#include <vector>

#include "source_mesh.h"

namespace qbvh16::compiler {

struct ImportOptions {
  // Folders besides the asset's own from which the asset may read the external files it names
  // (glTF buffers): `qbvh16 compile --resource-root DIR`. An asset never reads a file outside
  // these and its own folder (external_resource.h).
  std::vector<std::string> resource_roots;
};

// Reads OBJ, PLY, OFF, STL (ASCII and binary), glTF, GLB (with KHR_draco_mesh_compression and
// KHR_mesh_quantization) and Draco .drc files, chosen by extension (case-insensitive).
// Polygons with more than three vertices are split into triangles that tile them exactly,
// concave ones and bridged holes included (polygon_triangulation.h). Degenerate input that is
// still a triangle (zero area, repeated index) is kept; the compiler decides what to do with it.
// Throws ImportError naming the file and the problem: unreadable or truncated file, unknown
// extension, a face index out of range, non-finite coordinates, an unsupported required glTF
// extension, a glTF 1.0 asset, an external file the asset may not read (external_resource.h),
// a file with no triangles. OBJ `usemtl` groups become material ids; `mtllib` is never opened.
SourceMesh import_mesh(const std::string& path, const ImportOptions& options = {});

// Welds bit-identical positions (after transforms) and drops the vertices no triangle uses.
// The vertex order is the order of first use by the triangles, so the result does not depend
// on how the file ordered its vertex table. Used by every importer; exposed for tests.
void weld_positions(SourceMesh& mesh);

}  // namespace qbvh16::compiler
