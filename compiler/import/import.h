// import.h - read a scene file into a SourceMesh.
#pragma once

#include <array>
#include <optional>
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

// A scene that draws some mesh more than once (a glTF whose nodes share a mesh): each drawn mesh
// once, in its own space, and one instance for each draw. to_world is the draw's node transform
// (object to world, 3x4 row-major, in double).
struct MeshInstance {
  uint32_t mesh = 0;
  std::array<double, 12> to_world = {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0};
};
struct SourceScene {
  std::vector<SourceMesh> meshes;       // checked and welded as import_mesh's
  std::vector<std::string> mesh_names;  // "mesh K": the file's own index of each
  std::vector<MeshInstance> instances;  // in the file's drawing order
};

// The scene's instances where the file reuses geometry: a glTF or GLB whose nodes draw a mesh
// more than once. Every other file, and a glTF that draws each mesh once, gives nothing: its
// import_mesh is the whole scene. Material ids are numbered over the whole file, as import_mesh
// numbers them, and every mesh's material_count is the file's. Throws ImportError as
// import_mesh does.
std::optional<SourceScene> import_instances(const std::string& path, const ImportOptions& options = {});

// A mesh handed over in memory (the Python package's compile from NumPy arrays), checked and
// welded as a file's would be. Faces are polygons: face f has face_sizes[f] corners (3 where
// face_sizes is null), read in order from face_indices; polygons of more corners are split as a
// file's are (polygon_triangulation.h). materials, where not null, gives each face's material
// id (kept as given: hits report these ids). Indices are signed so that a negative one is
// reported rather than wrapped. Throws ImportError("<name>: <problem>"): a corner out of range,
// a face of fewer than 3 corners, a non-finite vertex used by a face, no faces.
struct MeshArrays {
  const double* positions = nullptr;  // vertex_count rows of x, y, z
  uint64_t vertex_count = 0;
  const int64_t* face_indices = nullptr;  // the corners of every face, one after another
  uint64_t face_index_count = 0;
  const int64_t* face_sizes = nullptr;  // corners per face, or null: triangles
  uint64_t face_count = 0;
  const int64_t* materials = nullptr;  // one per face, or null: one material
};
SourceMesh mesh_from_arrays(const MeshArrays& arrays, const std::string& name);

// Welds bit-identical positions (after transforms) and drops the vertices no triangle uses.
// The vertex order is the order of first use by the triangles, so the result does not depend
// on how the file ordered its vertex table. Used by every importer; exposed for tests.
void weld_positions(SourceMesh& mesh);

}  // namespace qbvh16::compiler
