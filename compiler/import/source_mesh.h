// source_mesh.h - the compiler's input: one indexed triangle mesh in world space.
//
// Every importer (OBJ, PLY, OFF, STL, glTF/GLB, Draco) produces this, whatever the file held:
// several meshes and nodes are flattened into one mesh with their transforms applied, and
// positions that are bit-identical are welded into one vertex so that the quad pairing sees the
// connectivity even in unindexed files (STL, or any file that repeats positions).
#pragma once

#include <array>
#include <cstdint>
#include <stdexcept>
#include <string>
#include <vector>

namespace qbvh16::compiler {

struct SourceMesh {
  std::vector<std::array<double, 3>> positions;    // welded: no two are bit-identical
  std::vector<std::array<uint32_t, 3>> triangles;  // indices into positions
  std::vector<uint32_t> triangle_material;         // one per triangle, 0..material_count-1
  uint32_t material_count = 1;
};

// Thrown by the importers. what() names the file and the problem, for example
// "bunny.obj: line 12: face index 900 is out of range (the file has 453 vertices)".
class ImportError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

}  // namespace qbvh16::compiler
