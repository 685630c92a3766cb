// cracks.h - how far a file's decoded geometry is from closed: gaps at shared vertices, and
// rays that leak through shared edges and vertices.
//
// A file stores each leaf's vertices on their own, so in paper mode one source vertex shared by
// triangles of different leaves decodes to a different float point in each leaf. Two figures
// measure what that costs, both against the welded source mesh the file was compiled from:
//
//  - gaps: every decoded triangle is matched to its source triangle (by the file's ids, or to
//    the nearest source triangle in cyclic corner order, see cracks.cpp), so each decoded
//    corner is a copy of a known source vertex; a source vertex used by two or more triangles
//    whose copies are not all bit-identical has a gap, of the largest distance between two of
//    its copies. A match another source triangle could have made as well is counted apart
//    (ambiguous_matches) and its copies never make a gap;
//  - leaks: rays aimed exactly at points of interior edges and interior vertices of the decoded
//    geometry; a ray that crosses the surface at such a point must hit the surface at or
//    before it (t <= 1 + 1e-4, plus what float rounding can move it; cracks.cpp). Rays are
//    aimed only where the source surface is proper and crossed by the ray (no degenerate or
//    doubled incident faces, not a corner the ray only touches): elsewhere no file can close it.
//
// These are measurements. Whether they fail a file is the validator's call (validate.h).
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "qbvh16/scene.h"

namespace qbvh16::validate {

// The mesh a file was compiled from, as far as the measures need it: welded positions (no two
// bit-identical, as every importer leaves them) and triangles indexing them. The validator
// imports nothing itself: the program hands it the importer's mesh (cmd_validate.cpp).
struct SourceGeometry {
  std::vector<std::array<double, 3>> positions;
  std::vector<std::array<uint32_t, 3>> triangles;
};

struct CrackOptions {
  uint64_t leak_rays = 100000;  // rays shot at shared edges and vertices
  uint64_t seed = 1;            // the same seed gives the same rays on every machine
};

struct LeakExample {
  float org[3], dir[3], target[3];
  float t;        // the closest hit's t, +inf on a miss (the target is at t = 1)
  uint32_t prim;  // its triangle id, kInvalidId on a miss
};

struct CrackReport {
  double scene_diagonal = 0;  // of the source mesh's bounds
  // Matching decoded copies to source vertices.
  uint64_t decoded_copies = 0;       // vertex copies of the file's triangles (a quad's shared
                                     // corners counted once per triangle)
  double max_match_distance = 0;     // largest distance from a copy to its source vertex
  std::string matching;              // "source triangle ids" (--keep-ids) or "nearest source triangle"
  uint64_t ambiguous_matches = 0;    // decoded triangles another source triangle fits as well:
                                     // their copies never count as gaps
  // Gaps.
  uint64_t shared_vertices = 0;  // source vertices used by two or more source triangles
  uint64_t gaps = 0;             // ... whose decoded copies are not all bit-identical
  double max_gap = 0;            // world units, 0 when there is no gap
  double max_gap_relative = 0;   // max_gap / scene_diagonal
  // Leaks.
  uint64_t interior_edges = 0, interior_vertices = 0;  // the targets rays may be aimed at
  uint64_t rays_tested = 0;
  uint64_t leaks = 0;
  std::vector<LeakExample> leak_examples;  // the first few leaking rays

  nlohmann::json to_json() const;
};

// Measures gaps and leaks of `scene` against the mesh it was compiled from. Deterministic: the
// same file, mesh and options give the same report.
CrackReport measure_cracks(const Scene& scene, const SourceGeometry& source, const CrackOptions& options = {});

}  // namespace qbvh16::validate
