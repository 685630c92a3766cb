// validate.h - `qbvh16 validate`: is a file intact, and are its boxes conservative?
//
// Integrity: header, version, section table, checksums, every index in range, every primitive
// reachable exactly once, no cycles (file_check.h, then an explicit walk of the tree).
// Conservativeness: every decoded node box contains the decoded boxes of its children and the
// decoded vertices of its primitives, compared exactly as floats (no tolerance): this is the
// property that makes the traversal never miss a triangle the ray hits.
// Cracks (with a source mesh): gaps at shared vertices and leaking rays, cracks.h. They are
// measurements for paper and float files; a file whose header claims watertightness fails on them.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "cracks.h"

namespace qbvh16::validate {

struct Report {
  std::string file;
  bool usable = false;  // false: not a readable qbvh16 file at all (exit 2)
  std::vector<std::string> failures;
  // What was checked, for the report.
  uint64_t node_pairs = 0, leaves = 0, primitives = 0, triangles = 0;
  uint64_t boxes_checked = 0, vertices_checked = 0, primitives_reached = 0;
  // The header's kFeatureWatertight: shared vertices must decode to one point, so gaps and
  // leaks are failures rather than measurements.
  bool watertight_claimed = false;
  std::optional<CrackReport> cracks;  // measured when a source mesh was given and the file is intact

  bool valid() const { return usable && failures.empty(); }
  int exit_code() const { return !usable ? 2 : (failures.empty() ? 0 : 1); }
  nlohmann::json to_json() const;
};

Report validate_bytes(const uint8_t* data, uint64_t size, const std::string& name);
Report validate_file(const std::string& path);

// The same, then (when the file is intact) the crack measurement against the mesh it was
// compiled from.
Report validate_bytes(const uint8_t* data, uint64_t size, const std::string& name,
                      const SourceGeometry& source, const CrackOptions& options = {});
Report validate_file(const std::string& path, const SourceGeometry& source, const CrackOptions& options = {});

}  // namespace qbvh16::validate
