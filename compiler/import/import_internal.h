// import_internal.h - what the per-format readers share; not part of the public interface.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "import.h"
#include "source_mesh.h"

namespace qbvh16::compiler::detail {

// Throws ImportError("<path>: <problem>"): every importer error goes through here so that the
// message always names the file first.
[[noreturn]] void fail(const std::string& path, const std::string& problem);

// Reads a whole file; fails if it cannot be opened or is empty.
std::vector<char> read_file_bytes(const std::string& path);

// Counts a file's header declares, for comparison with what a reader delivered.
struct DeclaredCounts {
  std::optional<size_t> vertices;
  std::optional<size_t> faces;
  // ASCII OFF: the vertex coordinates parsed as double, in file order (OpenMesh's
  // readers parse float), or empty where the layout did not allow it.
  std::vector<std::array<double, 3>> exact_positions;
};

// Checks (mesh_file_checks.cpp) on the raw bytes of OFF/PLY files that OpenMesh does not
// make: non-finite numbers in text, malformed headers. `ext` is lowercase without the dot.
DeclaredCounts check_mesh_file(const std::string& path, const std::string& ext,
                               const std::vector<char>& bytes);

// Tells binary from ASCII STL by the binary size rule; fails on a truncated binary file, an
// ASCII file without "endsolid", or a non-finite vertex coordinate.
enum class StlKind { kAscii, kBinary };
StlKind classify_stl(const std::string& path, const std::vector<char>& bytes);

// The checks every import ends with, after welding: triangles to compile, one material id per
// triangle below material_count, no non-finite vertex that a triangle uses.
void check_imported(const std::string& path, const SourceMesh& mesh);

// Per-format readers. They fill positions, triangles, triangle_material and material_count;
// the caller (import_mesh) checks for finiteness and emptiness and welds afterwards.
SourceMesh import_openmesh(const std::string& path, const std::string& ext);  // ply off stl
SourceMesh import_gltf(const std::string& path, const ImportOptions& options);  // .gltf .glb
// The glTF's drawn meshes and the nodes that draw them, when some mesh is drawn more than once;
// nothing otherwise (import_gltf's one mesh is then the whole scene).
std::optional<SourceScene> import_gltf_instances(const std::string& path, const ImportOptions& options);
SourceMesh import_obj(const std::string& path);       // .obj
SourceMesh import_drc(const std::string& path);       // .drc
SourceMesh import_binary_stl(const std::string& path);  // binary .stl, through Draco

// A decoded Draco mesh: positions per Draco point, triangles indexing them.
struct DracoGeometry {
  std::vector<std::array<double, 3>> positions;
  std::vector<std::array<uint32_t, 3>> triangles;
};

// Decodes a Draco-compressed mesh from memory. position_unique_id selects the position attribute
// by its unique id (glTF's KHR_draco_mesh_compression names it that way); a negative id takes the
// POSITION attribute (.drc files). For integer attributes, gltf_normalized (when set) overrides
// the stream's own normalized flag, because in glTF the accessor is the authority. `where`
// prefixes problems, e.g. "mesh 0 primitive 1: ".
DracoGeometry decode_draco_mesh(const char* data, size_t size, const std::string& path,
                                const std::string& where, int position_unique_id,
                                std::optional<bool> gltf_normalized);

// Refuses (ImportError) a Draco stream whose header declares more faces or vertices than its
// size could plausibly hold, before Draco's decoder allocates for them (draco_header.cpp).
void check_draco_declared_counts(const char* data, size_t size, const std::string& path, const std::string& where);

// The glTF dequantization rule for a normalized integer component (glTF 2.0, "Animations" and
// KHR_mesh_quantization): signed values map to [-1, 1] with max(c / MAX, -1), unsigned to [0, 1].
// `bits` is 8 or 16, `is_signed` tells the type.
double normalize_integer(double c, int bits, bool is_signed);

}  // namespace qbvh16::compiler::detail
