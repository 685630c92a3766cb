// import_arrays.cpp - mesh_from_arrays(): a mesh handed over in memory, checked as a file is.
//
// The Python package compiles from NumPy arrays through here, so an array mesh meets the same
// rules as one read from a file: polygons split by the same triangulation, bit-identical
// positions welded, non-finite vertices and out-of-range corners refused with a message that
// names the face.

#include <algorithm>
#include <limits>
#include <string>
#include <vector>

#include "import.h"
#include "import_internal.h"
#include "polygon_triangulation.h"

namespace qbvh16::compiler {

SourceMesh mesh_from_arrays(const MeshArrays& a, const std::string& name) {
  using detail::fail;
  if (a.face_count == 0) fail(name, "no faces");
  if (a.vertex_count == 0) fail(name, "no vertices");
  if (a.vertex_count > std::numeric_limits<uint32_t>::max())
    fail(name, std::to_string(a.vertex_count) + " vertices: at most 2^32 - 1 can be indexed");
  if (!a.positions || !a.face_indices) fail(name, "internal error: missing vertex or face arrays");

  SourceMesh mesh;
  mesh.positions.resize(a.vertex_count);
  for (uint64_t v = 0; v < a.vertex_count; ++v)
    mesh.positions[v] = {a.positions[3 * v], a.positions[3 * v + 1], a.positions[3 * v + 2]};

  // Materials are kept as given, so that a hit's material is the id the caller passed; the
  // largest id must leave room for material_count (one more than it) in 32 bits.
  constexpr int64_t kMaxMaterial = int64_t(std::numeric_limits<uint32_t>::max()) - 1;
  int64_t largest_material = 0;

  uint64_t next = 0;  // the first corner of face f in face_indices
  std::vector<uint32_t> polygon;
  mesh.triangles.reserve(a.face_count);
  for (uint64_t f = 0; f < a.face_count; ++f) {
    const std::string face = "face " + std::to_string(f);
    const int64_t size = a.face_sizes ? a.face_sizes[f] : 3;
    if (size < 3) fail(name, face + " has " + std::to_string(size) + " corners; a face needs at least 3");
    if (uint64_t(size) > a.face_index_count - next)
      fail(name, face + " has " + std::to_string(size) + " corners, past the end of the " +
                     std::to_string(a.face_index_count) + " face indices");
    polygon.clear();
    for (int64_t k = 0; k < size; ++k) {
      const int64_t v = a.face_indices[next + uint64_t(k)];
      if (v < 0 || uint64_t(v) >= a.vertex_count)
        fail(name, face + " corner " + std::to_string(k) + ": vertex index " + std::to_string(v) +
                       " is out of range (there are " + std::to_string(a.vertex_count) + " vertices)");
      polygon.push_back(uint32_t(v));
    }
    next += uint64_t(size);
    uint32_t material = 0;
    if (a.materials) {
      const int64_t m = a.materials[f];
      if (m < 0 || m > kMaxMaterial)
        fail(name, face + ": material id " + std::to_string(m) + " is outside 0.." + std::to_string(kMaxMaterial));
      material = uint32_t(m);
      largest_material = std::max(largest_material, m);
    }
    if (size == 3)
      mesh.triangles.push_back({polygon[0], polygon[1], polygon[2]});
    else
      detail::triangulate_polygon(mesh.positions, polygon, mesh.triangles);
    mesh.triangle_material.resize(mesh.triangles.size(), material);
  }
  if (next != a.face_index_count)
    fail(name, std::to_string(a.face_index_count - next) + " face indices are left over after the " +
                   std::to_string(a.face_count) + " faces");
  mesh.material_count = uint32_t(largest_material + 1);
  weld_positions(mesh);
  detail::check_imported(name, mesh);
  return mesh;
}

}  // namespace qbvh16::compiler
