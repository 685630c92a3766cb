// file_check.h - the structural checks every reader runs before it trusts a file.
//
// Host code, standard library only (the format library), shared by the compiler's statistics,
// the CPU runtime, the CUDA runtime's loader and the validator. After check_file() succeeds,
// every index in the file is in range, the tree is a tree (each pair and leaf referenced once,
// children after parents, so no cycles) no deeper than kMaxTreeDepth, and the SceneView it fills
// points at sections of the right sizes: the traversal may then follow indices without further
// checks. Whether boxes are conservative is the validator's question, not a safety one.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "qbvh16/detail/format.h"
#include "qbvh16/detail/scene_view.h"

namespace qbvh16 {

struct CheckOptions {
  // CRC-32 of every section's payload. The header CRC (header and table) is always checked:
  // it is cheap, and the structure cannot be trusted without it.
  bool verify_checksums = true;
};

struct SectionInfo {
  SectionEntry entry;
  bool known;  // a section type this reader understands
};

struct FileCheck {
  std::vector<std::string> problems;  // empty when the file is usable
  FileHeader header{};                // valid when the header could be read
  std::vector<SectionInfo> sections;  // the section table as read
  SceneView view;                     // valid only when problems is empty
  const uint8_t* metadata = nullptr;  // optional Metadata section, else null
  uint64_t metadata_size = 0;
  const uint32_t* material_ids = nullptr;  // optional MaterialIds section, else null
  // Optional SourceTriangleIds: per hit id, the index of the source triangle it came from
  // (kInvalidId for the absent second triangle of a lone quad), else null.
  const uint32_t* source_triangle_ids = nullptr;
  // An instanced scene (kFeatureInstances): its instances, and each object's own check, whose
  // views point into this file's ObjectFiles section. view then holds the instances' tree only
  // (pairs_f32, node_pair_count, leaf_count = primitive_count = the instances); its `instanced`
  // is set, and the one-level traversal must not be given it (instanced_view, below).
  const InstanceRecord* instances = nullptr;
  std::vector<FileCheck> objects;

  bool ok() const { return problems.empty(); }
};

// Checks the file image [data, data + size), which must be 8-byte aligned (64 for the
// section alignment to mean anything to a GPU upload). Collects every problem it can find;
// stops early only where going on would mean reading outside the file.
FileCheck check_file(const uint8_t* data, uint64_t size, const CheckOptions& options = {});

// The two-level traversal's view of a checked instanced scene: its tree and instances, and
// `object_views`, which the caller keeps alive (the objects' views, in order).
InstancedView instanced_view(const FileCheck& check, const SceneView* object_views);

// What a reader reports for a file that failed its checks: "NAME: first problem (and N more
// problems)". The CPU and CUDA loaders throw it, so both name a bad file alike.
std::string check_failure_message(const std::string& name, const FileCheck& check);

// The header CRC as the spec defines it: the header with header_crc = 0, then the table.
uint32_t header_checksum(const FileHeader& header, const SectionEntry* table, uint32_t count);

const char* section_type_name(uint32_t type);
// Why a section of this type is in a file, in a few words (for `qbvh16 info`).
const char* section_purpose(uint32_t type);

}  // namespace qbvh16
