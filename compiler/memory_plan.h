// memory_plan.h - what a compile holds in memory, estimated from the scene's counts, and the
// chunk size that keeps the SAH build within a limit (CompileOptions::memory_limit).
//
// Each stage's estimate is the sum of the arrays it keeps alive at its peak: element sizes
// times counts, the counts of nodes and leaves taken from the primitives at ratios that hold
// with room to spare on CGAL's meshes. Only the build grows with its chunk (the binary tree,
// 40-byte nodes, two per primitive, and its collapse); the mesh, the quads, the lattice plan
// and the file's own sections are needed whole, so they set a floor under which no limit can
// be met. The estimates were checked against measured peaks (bench/cpu/2026-12-22-memory-limit.md).
// A chunked build gives the same tree, so the same file, as the whole one: a limit changes the
// memory and the time of a compile, never its bytes.
#pragma once

#include <cstdint>

#include "compile.h"

namespace qbvh16::compiler {

struct MemoryPlan {
  uint64_t peak = 0;              // estimated peak of the whole compile, in bytes
  uint32_t chunk_primitives = 0;  // the build's chunk; 0 = the whole tree at once
};

// How the compile holds its mesh. framed: the stages read a local copy (frame.h); owned: the
// compile consumes the caller's mesh (compile_mesh of an rvalue), so it frees the world copy
// once framed. The copy the stages read loses its triangles after the pairing when it is the
// compile's own (framed, or owned).
struct MeshHolding {
  bool framed = false;
  bool owned = false;
};

// Before the pairing: throws WriteError when the limit is below what pairing this mesh needs.
void check_pairing_memory(const SourceMesh& mesh, MeshHolding holding, const CompileOptions& options);

// After the pairing, with the primitives' count: the chunk that fits the limit (none when the
// whole build fits, or without wide nodes, whose trees are small), or a WriteError naming
// what the scene needs at least.
MemoryPlan plan_memory(const SourceMesh& mesh, MeshHolding holding, uint64_t primitives, const CompileOptions& options);

// Whether the compile keeps the source's material a triangle past the pairing (which frees the
// rest of the triangles): clustered leaves of several materials read the materials of the
// quads' second triangles when they store a material a triangle.
inline bool keeps_triangle_materials(const SourceMesh& mesh, const CompileOptions& options) {
  return options.leaves == LeafLayout::Clusters && mesh.material_count > 1;
}

// Gives the pages of freed memory back to the system, between stages: the C library keeps
// freed blocks below its mapping threshold (the chunks' wide trees, the workers' arenas) for
// reuse, and at 13.3M triangles that was 117 MiB held into the next stage.
void return_freed_memory();

}  // namespace qbvh16::compiler
