// memory_plan.cpp - the per-stage estimates behind --memory-limit.
#include "memory_plan.h"

#include <algorithm>
#include <cstdio>
#include <string>

#if defined(__GLIBC__)
#include <malloc.h>
#endif

#include "quads.h"
#include "sah_builder.h"
#include "wide_collapse.h"
#include "writer.h"

namespace qbvh16::compiler {
namespace {

// Smallest chunk worth building: below it the top's sequential whole-range passes and the
// crowns (wide_collapse.cpp) outweigh the chunks' own work.
constexpr uint64_t kMinChunkPrimitives = 1u << 16;

// Ratios of primitives to wide nodes and to file leaves, conservative: at the default width
// and leaf size, armadillo has 21.7 primitives per node and 23.8 per leaf at 13.3M triangles,
// 22.4 and 24.8 at 213M.
constexpr uint64_t kPrimitivesPerWideNode = 20;
constexpr uint64_t kPrimitivesPerLeaf = 20;
constexpr uint64_t kFixedMargin = uint64_t(64) << 20;
uint64_t with_margin(uint64_t bytes) { return bytes + bytes / 16 + kFixedMargin; }

std::string gib(uint64_t bytes) {
  char text[32];
  std::snprintf(text, sizeof text, "%.2f GiB", double(bytes) / double(uint64_t(1) << 30));
  return text;
}

uint64_t positions_bytes(const SourceMesh& mesh) { return mesh.positions.size() * sizeof(mesh.positions[0]); }
uint64_t triangles_bytes(const SourceMesh& mesh) {
  return mesh.triangles.size() * (sizeof(mesh.triangles[0]) + sizeof(uint32_t));
}

// The mesh's copies during the pairing, and after it (MeshHolding).
uint64_t mesh_bytes(const SourceMesh& mesh, MeshHolding holding, bool paired) {
  const uint64_t whole = positions_bytes(mesh) + triangles_bytes(mesh);
  const uint64_t world = holding.framed && !holding.owned ? whole : 0;
  const bool stripped = paired && (holding.framed || holding.owned);
  return world + (stripped ? positions_bytes(mesh) : whole);
}

// The pairing's own arrays at their peak (triangle_adjacency.cpp, matching.cpp, quads.cpp):
// first the edge table (an 8-byte use per edge of each triangle, 12 bytes a vertex to file
// them) with the 12-byte neighbours; then the neighbours, the 24-byte perimeters and the
// matching's partner, best and active lists (4 bytes each a triangle); at the end the
// primitives written (one per two triangles) next to the neighbours and partners.
uint64_t pairing_bytes(const SourceMesh& mesh) {
  const uint64_t t = mesh.triangles.size(), v = mesh.positions.size();
  // (The active list grows by doubling: 8 bytes a triangle at worst.)
  return std::max({12 * v + 24 * t + 12 * t, 36 * t + 16 * t, 16 * t + sizeof(SourcePrimitive) * t / 2});
}

// Per primitive of a chunk, built and collapsed (sah_builder.h, wide_collapse.h): the copy of
// its 32-byte build records, its binary tree (two nodes), the collapse's 4-byte decision and
// 1-byte count per node, and the chunk's order.
uint64_t chunk_bytes_per_primitive() { return 32 + 2 * sizeof(BuildNode) + 2 * (4 + 1) + 4; }

struct StagePeaks {
  uint64_t pairing, build_floor, build_per_primitive, quantize, serialize;
};

StagePeaks stage_peaks(const SourceMesh& mesh, MeshHolding holding, uint64_t p, const CompileOptions& options) {
  const uint64_t mesh_b = mesh_bytes(mesh, holding, true);
  const uint64_t v = mesh.positions.size();
  const uint64_t prims = sizeof(SourcePrimitive) * p;
  const bool wide = options.wide_nodes(), watertight = options.mode == Mode::Watertight;
  StagePeaks s{};
  s.pairing = mesh_bytes(mesh, holding, false) + (is_quantized(options.mode) ? pairing_bytes(mesh) : prims);
  const uint64_t lattice = watertight ? 40 * v : 0;  // exact cells, snapped point, step a vertex
  const uint64_t points = watertight ? 12 * v : 0;   // the snapped points, kept to encode
  // A word a primitive; for clustered leaves two (a triangle's each), and, where the pairing
  // strips the mesh, the source's word a triangle that it then keeps (keeps_triangle_materials).
  const bool stripped = holding.framed || holding.owned;
  const uint64_t kept = stripped ? 4 * mesh.triangles.size() : 0;
  const uint64_t materials = mesh.material_count <= 1 ? 0 : keeps_triangle_materials(mesh, options) ? 8 * p + kept : 4 * p;
  if (wide) {
    const uint64_t nodes = p / kPrimitivesPerWideNode + 1, leaves = p / kPrimitivesPerLeaf + 1;
    const uint64_t wide_tree = sizeof(WideBuildNode) * nodes + 4 * p;
    // The file's sections: 24-byte quads, a decode record and a begin per leaf, 80-byte nodes.
    const uint64_t sections = 24 * p + 20 * leaves + 80 * nodes + materials;
    // The build without its chunk: the boxes (24 bytes) while the builder copies them into its
    // 32-byte records, then the records (kept to build each chunk again) with the wide tree
    // as it grows. The whole tree at once: the binary tree in place of the chunk.
    s.build_floor = mesh_b + prims + std::max(56 * p, 32 * p + wide_tree);
    s.build_per_primitive = chunk_bytes_per_primitive();
    // Quantization: the wide tree and its groups (an order and a 40-byte node each), then
    // either the lattice plan or the points with the sections, each node's decoded boxes and
    // each leaf's box and error.
    s.quantize = mesh_b + prims + wide_tree + 4 * p + 40 * leaves +
                 std::max(lattice, points + sections + (24 + 192) * nodes + 32 * leaves);
    s.serialize = mesh_b + prims + 2 * sections;  // the sections and the file's bytes
  } else {
    // A binary tree with leaves of up to leaf_size: about two nodes per half-full leaf.
    const uint64_t nodes = 4 * p / options.effective_leaf_size() + 1;
    const uint64_t tree = sizeof(BuildNode) * nodes + 4 * p;
    const uint64_t sections = (is_quantized(options.mode) ? 24 : sizeof(TriangleF32)) * p +
                              (is_quantized(options.mode) ? sizeof(NodePairQ16) : sizeof(NodePairF32)) * nodes / 2 +
                              20 * nodes + materials;
    s.build_floor = mesh_b + prims + std::max(56 * p, 32 * p + tree);
    s.build_per_primitive = 0;
    // The tree, each node's decoded box, leaf and pair numbers, and per leaf a box and an error.
    s.quantize = mesh_b + prims + tree + (24 + 12 + 32) * nodes + std::max(lattice, points + sections);
    s.serialize = mesh_b + prims + 2 * sections;
  }
  return s;
}

void fail(const CompileOptions& options, uint64_t needed, const char* what) {
  throw WriteError("--memory-limit " + gib(options.memory_limit) + " is below the " + gib(needed) + " that " + what +
                   " needs for this scene; raise the limit, or compile on a larger machine");
}

}  // namespace

void check_pairing_memory(const SourceMesh& mesh, MeshHolding holding, const CompileOptions& options) {
  const uint64_t needed = with_margin(stage_peaks(mesh, holding, 0, options).pairing);
  if (options.memory_limit < needed) fail(options, needed, "pairing the triangles into quads");
}

MemoryPlan plan_memory(const SourceMesh& mesh, MeshHolding holding, uint64_t primitives,
                       const CompileOptions& options) {
  const StagePeaks s = stage_peaks(mesh, holding, primitives, options);
  MemoryPlan plan;
  const uint64_t floor = with_margin(std::max({s.pairing, s.quantize, s.serialize}));
  if (options.memory_limit < floor) fail(options, floor, "the mesh, its quads and the file's sections");
  plan.peak = std::max(floor, with_margin(s.build_floor + s.build_per_primitive * primitives));
  if (plan.peak <= options.memory_limit) return plan;
  if (!options.wide_nodes()) fail(options, plan.peak, "the SAH build (in one piece without wide nodes)");
  // A chunk as large as the limit allows after the build's floor (and the margin).
  const uint64_t usable = options.memory_limit > kFixedMargin ? (options.memory_limit - kFixedMargin) / 17 * 16 : 0;
  const uint64_t smallest = s.build_floor + s.build_per_primitive * kMinChunkPrimitives;
  if (usable < smallest) fail(options, with_margin(smallest), "the SAH build, in its smallest chunks,");
  const uint64_t chunk = (usable - s.build_floor) / s.build_per_primitive;
  plan.chunk_primitives = uint32_t(std::min<uint64_t>(chunk, primitives));
  plan.peak = std::max(floor, with_margin(s.build_floor + s.build_per_primitive * plan.chunk_primitives));
  return plan;
}

void return_freed_memory() {
#if defined(__GLIBC__)
  malloc_trim(0);
#endif
}

}  // namespace qbvh16::compiler
