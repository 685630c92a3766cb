// writer.cpp - header, section table and 64-byte aligned sections; limits as hard errors.
#include "writer.h"

#include <cstring>

#include "qbvh16/detail/crc32.h"
#include "qbvh16/detail/file_check.h"

namespace qbvh16::compiler {
namespace {

struct PendingSection {
  SectionType type;
  bool required;
  const void* data;
  uint64_t size;
};

template <class T>
PendingSection section(SectionType type, bool required, const std::vector<T>& v) {
  return PendingSection{type, required, v.data(), uint64_t(v.size()) * sizeof(T)};
}

uint64_t align_up(uint64_t x) { return (x + kSectionAlignment - 1) / kSectionAlignment * kSectionAlignment; }

void check_limits(const EncodedScene& s) {
  const std::string limit = "format limit exceeded: ";
  if (s.primitive_count() == 0) throw WriteError("the scene has no primitives");
  if (s.primitive_count() > kMaxPrimitives)
    throw WriteError(limit + std::to_string(s.primitive_count()) + " primitives, at most " +
                     std::to_string(kMaxPrimitives));
  if (s.leaf_count() > kMaxLeaves)
    throw WriteError(limit + std::to_string(s.leaf_count()) + " leaves, at most " + std::to_string(kMaxLeaves));
  if (s.node_pair_count() > kMaxNodePairs)
    throw WriteError(limit + std::to_string(s.node_pair_count()) + " node pairs, at most " +
                     std::to_string(kMaxNodePairs));
  const uint32_t max_leaf = max_leaf_primitives_limit(s.wide());
  if (s.max_leaf_primitives < 1 || s.max_leaf_primitives > max_leaf)
    throw WriteError(limit + "a leaf of " + std::to_string(s.max_leaf_primitives) + " primitives, at most " +
                     std::to_string(max_leaf));
  if (s.tree_depth < 1 || s.tree_depth > kMaxTreeDepth)
    throw WriteError(limit + "tree depth " + std::to_string(s.tree_depth) + ", at most " +
                     std::to_string(kMaxTreeDepth));
  if (!s.material_ids.empty() && s.material_ids.size() != s.primitive_count())
    throw WriteError("material ids do not match the primitives");
  if (!s.triangle_materials.empty())
    throw WriteError("internal error: materials per triangle are stored only in clusters");
  const uint64_t ids = is_quantized(s.mode) ? 2 * s.primitive_count() : s.primitive_count();
  if (!s.source_triangle_ids.empty() && s.source_triangle_ids.size() != ids)
    throw WriteError("source triangle ids do not match the hit ids");
  if (s.wide() && (s.mode != Mode::Watertight || !s.pairs_q16.empty()))
    throw WriteError("wide nodes are for watertight mode, instead of node pairs");
  if (s.clustered() && (!s.wide() || !s.quads.empty() || s.cluster_headers.size() != s.leaf_count()))
    throw WriteError("clustered leaves are for wide nodes, one cluster a leaf, instead of quads");
  if (!s.cluster_materials.empty() && (!s.clustered() || !s.material_ids.empty()))
    throw WriteError("cluster materials are for clustered leaves, instead of material ids");
}

}  // namespace

std::vector<uint8_t> serialize(const EncodedScene& s) {
  check_limits(s);
  const bool paper = is_quantized(s.mode);
  const bool watertight = s.mode == Mode::Watertight;
  const std::vector<VertexLattice> lattice = {s.lattice};
  std::vector<PendingSection> sections;
  if (paper) {
    if (s.wide())
      sections.push_back(section(SectionType::WideNodesQ8, true, s.wide_nodes));
    else
      sections.push_back(section(SectionType::NodePairsQ16, true, s.pairs_q16));
    if (s.clustered()) {
      sections.push_back(section(SectionType::VertexLattice, true, lattice));
      sections.push_back(section(SectionType::ClusterHeaders, true, s.cluster_headers));
    } else if (watertight) {
      sections.push_back(section(SectionType::VertexLattice, true, lattice));
      sections.push_back(section(SectionType::LeafDecodeLattice, true, s.leaf_lattice));
      if (!s.leaf_high_begin.empty()) {
        sections.push_back(section(SectionType::LeafWideBegin, true, s.leaf_high_begin));
        sections.push_back(section(SectionType::QuadsHigh16, true, s.quads_high));
      }
    } else {
      sections.push_back(section(SectionType::LeafDecodeQ16, true, s.leaf_decode));
    }
    sections.push_back(section(SectionType::LeafPrimitiveBegin, true, s.leaf_begin));
    if (s.clustered())
      sections.push_back(section(SectionType::ClusterData, true, s.cluster_data));
    else
      sections.push_back(section(SectionType::QuadsQ16, true, s.quads));
  } else {
    sections.push_back(section(SectionType::NodePairsF32, true, s.pairs_f32));
    sections.push_back(section(SectionType::LeafPrimitiveBegin, true, s.leaf_begin));
    sections.push_back(section(SectionType::TrianglesF32, true, s.triangles));
  }
  const std::vector<SceneFrame> frame = {s.frame};
  if (s.framed) sections.push_back(section(SectionType::SceneFrame, true, frame));
  if (!s.material_ids.empty()) sections.push_back(section(SectionType::MaterialIds, false, s.material_ids));
  if (!s.cluster_materials.empty())
    sections.push_back(section(SectionType::ClusterMaterials, false, s.cluster_materials));
  if (!s.source_triangle_ids.empty())
    sections.push_back(section(SectionType::SourceTriangleIds, false, s.source_triangle_ids));
  if (!s.metadata.empty())
    sections.push_back(PendingSection{SectionType::Metadata, false, s.metadata.data(), s.metadata.size()});

  FileHeader h{};
  std::memcpy(h.magic, kMagic, sizeof kMagic);
  h.version_major = kVersionMajor;
  // The oldest minor version that has every feature used, so that a file without wide nodes
  // stays byte for byte what format 1.2 wrote (1.2 writers wrote 2 for every file).
  h.version_minor = s.clustered() ? 4 : s.wide() ? 3 : 2;
  h.header_size = sizeof(FileHeader);
  h.feature_flags = (paper ? uint32_t{kFeatureQuantized} : uint32_t{0}) |
                    (watertight ? uint32_t{kFeatureWatertight} : uint32_t{0}) |
                    (s.framed ? uint32_t{kFeatureFrame} : uint32_t{0}) |
                    (s.wide() ? uint32_t{kFeatureWideNodes} : uint32_t{0}) |
                    (s.clustered() ? uint32_t{kFeatureClusters} : uint32_t{0});
  h.section_count = uint32_t(sections.size());
  h.section_table_offset = sizeof(FileHeader);
  for (int a = 0; a < 3; ++a) {
    h.scene_min[a] = s.scene_min[a];
    h.scene_max[a] = s.scene_max[a];
    h.box_grid_origin[a] = s.grid_origin[a];
  }
  h.box_grid_step = s.grid_step;
  h.triangle_count = s.triangle_count;
  h.primitive_count = s.primitive_count();
  h.node_pair_count = uint32_t(s.node_pair_count());
  h.leaf_count = uint32_t(s.leaf_count());
  h.max_leaf_primitives = s.max_leaf_primitives;
  h.tree_depth = s.tree_depth;

  std::vector<SectionEntry> table(sections.size());
  uint64_t offset = align_up(sizeof(FileHeader) + sections.size() * sizeof(SectionEntry));
  for (size_t i = 0; i < sections.size(); ++i) {
    table[i] = SectionEntry{uint32_t(sections[i].type), sections[i].required ? uint32_t{kSectionRequired} : uint32_t{0},
                            offset, sections[i].size, crc32(sections[i].data, sections[i].size), 0};
    offset = align_up(offset + sections[i].size);
  }
  // The file ends with the last payload; only the gaps between sections are padded.
  h.file_size = sections.empty() ? offset : table.back().offset + table.back().size;
  h.header_crc = header_checksum(h, table.data(), uint32_t(table.size()));

  std::vector<uint8_t> bytes(h.file_size, 0);
  std::memcpy(bytes.data(), &h, sizeof h);
  std::memcpy(bytes.data() + sizeof h, table.data(), table.size() * sizeof(SectionEntry));
  for (size_t i = 0; i < sections.size(); ++i)
    if (sections[i].size) std::memcpy(bytes.data() + table[i].offset, sections[i].data, sections[i].size);
  return bytes;
}

}  // namespace qbvh16::compiler
