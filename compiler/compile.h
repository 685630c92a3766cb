// compile.h - the whole compiler pipeline: import -> quads -> SAH build -> quantize -> write.
#pragma once

#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "encoded_scene.h"
#include "frame.h"
#include "import/source_mesh.h"

namespace qbvh16::compiler {

// The tree's nodes: wide nodes (format 1.3, watertight mode only) or the paper's sibling pairs.
// Auto, the default, takes wide nodes where they can be, measured faster than pairs on the CPU at
// the same size (bench/cpu/2026-12-16-wide-default.md).
enum class NodeLayout { Auto, Pairs, Wide };

// The leaves of a wide tree: quads of four 16-bit offsets each (format 1.3), or clusters of
// shared, bit-packed vertices and small indices (format 1.4, clusters.h).
enum class LeafLayout { Quads, Clusters };

struct CompileOptions {
  Mode mode = Mode::Watertight;  // the default: as small as paper mode, and crack-free
  uint32_t leaf_size = 0;  // primitives per leaf; 0 = the mode's default (16 quads / 4 triangles)
  NodeLayout nodes = NodeLayout::Auto;
  uint32_t node_width = 8;  // with wide nodes: children per node, 2..kWideNodeWidth
  LeafLayout leaves = LeafLayout::Quads;  // Clusters needs wide nodes
  unsigned threads = 1;
  uint32_t sah_bins = 32;  // 0: full sweep SAH
  unsigned subdivide = 0;  // compile_files: midpoint subdivision levels applied after import
  bool keep_ids = false;   // write the hit id -> source triangle map (SourceTriangleIds)
  double max_error = 0;    // watertight: decode error budget in world units (0 = none)
  double max_error_relative = 0;  // the same relative to the scene diagonal (0 = none)
  FramePolicy frame = FramePolicy::Auto;  // scene frame (format 1.2) where world space fails
  // Bytes the compile may hold (0: no limit). Scenes whose whole binary tree would not fit
  // are built in chunks (memory_plan.h), slower (each chunk is built twice) but to the same
  // bytes; below what the mesh, the quads and the file's sections need, a WriteError says how
  // much the scene needs.
  uint64_t memory_limit = 0;
  // Primitives per chunk of the SAH build, whatever the limit (0: as the limit needs); for
  // tests and measurements.
  uint32_t build_chunk = 0;
  bool progress = false;   // progress lines on stderr
  std::string source_name; // recorded in the metadata (a file name, never a full path)
  std::vector<std::string> resource_roots;  // compile_files: where else an asset may read its
                                            // buffers (ImportOptions, external_resource.h)
  // compile_files: a glTF that draws a mesh more than once becomes an instanced scene (format
  // 1.5: each mesh compiled once, its draws instances, link.h) unless this is set; then every
  // draw is flattened into one mesh, as before 1.5.
  bool flatten = false;

  // Whether the file gets wide nodes: Wide, or Auto in watertight mode.
  bool wide_nodes() const {
    return nodes == NodeLayout::Wide || (nodes == NodeLayout::Auto && mode == Mode::Watertight);
  }
  uint32_t effective_leaf_size() const {
    return leaf_size ? leaf_size : wide_nodes() ? 6 : is_quantized(mode) ? 16 : 4;
  }
};

struct CompileStats {
  uint64_t triangles = 0;        // source triangles
  uint64_t stored_triangles = 0; // triangles in the file (a collapsed quad keeps one)
  uint64_t quads = 0;
  uint64_t lone_triangles = 0;
  uint64_t unpairable_triangles = 0;
  uint64_t primitives = 0;
  uint64_t nodes = 0;            // stored nodes (2 per pair, the root not stored)
  uint64_t leaves = 0;
  uint32_t depth = 0;
  double sah_cost = 0;
  uint64_t bytes_total = 0;
  std::map<std::string, uint64_t> bytes_by_section;
  double max_vertex_error = 0;
  double max_vertex_error_relative = 0;
  double scene_diagonal = 0;
  uint64_t precise_leaves = 0;  // leaves at 32-bit precision to meet --max-error
  uint64_t precise_bytes = 0;   // what they cost: LeafWideBegin + QuadsHigh16
  bool clustered = false;       // clustered leaves (format 1.4): then the four below
  uint64_t cluster_vertices = 0;     // distinct vertices stored, summed over clusters
  uint64_t cluster_vertex_bits = 0;  // bits of the vertex streams
  uint64_t cluster_index_bits = 0;   // bits of the index streams
  uint64_t cluster_palettes = 0;     // clusters of several materials
  bool framed = false;       // stored in a scene frame (kFeatureFrame)
  int32_t frame_exponent = 0;
  uint32_t build_chunks = 1;         // pieces of the SAH build (more than 1 under a memory limit)
  uint64_t estimated_peak_bytes = 0;  // with a memory limit: memory_plan.h's estimate
  std::vector<std::pair<std::string, double>> seconds;  // by stage, in pipeline order
  // An instanced scene (format 1.5; else all 0): its objects and instances, and the triangles
  // the instances draw. The figures above then sum (or, for errors and depth, take the largest
  // of) the objects' own: triangles counts each object's once.
  uint64_t objects = 0;
  uint64_t instances = 0;
  uint64_t instanced_triangles = 0;

  // Adds an object's figures to an instanced scene's (all but the file's bytes and sections).
  void add_object(const CompileStats& object);

  double quad_share() const { return triangles ? double(2 * quads) / double(triangles) : 0.0; }
  double bytes_per_triangle() const { return triangles ? double(bytes_total) / double(triangles) : 0.0; }
  nlohmann::json to_json() const;
};

// Runs every stage after import and returns the file's bytes.
std::vector<uint8_t> compile_mesh(const SourceMesh& mesh, const CompileOptions& options, CompileStats* stats);
// The same, consuming the mesh: its triangles are freed once paired (16 bytes a triangle less
// from the build on), its other arrays when the compile ends. The same bytes.
std::vector<uint8_t> compile_mesh(SourceMesh&& mesh, const CompileOptions& options, CompileStats* stats);

// import_mesh for each input (then subdivided), placed side by side in one scene when there are
// several (side_by_side.h), then compile_mesh: the file's bytes, which the caller writes (the
// program with write_file, atomic_file.h). One glTF that draws a mesh more than once gives an
// instanced scene instead (CompileOptions::flatten). Throws ImportError or WriteError naming the
// input.
std::vector<uint8_t> compile_files(const std::vector<std::string>& inputs, const CompileOptions& options,
                                   CompileStats* stats);

const char* mode_name(Mode mode);

}  // namespace qbvh16::compiler
