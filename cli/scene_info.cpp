// scene_info.cpp - the description of a loaded file (scene_info.h).
#include "scene_info.h"

#include <algorithm>
#include <cmath>

#include "qbvh16/detail/decode.h"

namespace qbvh16::tools {

// A cluster's vertex count is not stored: it is one more than the largest index its quads name.
nlohmann::json cluster_parts(const Scene& scene) {
  const SceneView& v = scene.view();
  uint64_t vertices = 0, vertex_bits = 0, index_bits = 0;
  for (uint32_t l = 0; l < v.leaf_count; ++l) {
    const ClusterDecode c = open_cluster(v, l);
    const uint32_t quads = v.leaf_begin[l + 1] - v.leaf_begin[l];
    uint32_t count = 0;
    for (uint32_t q = 0; q < quads; ++q)
      for (uint32_t k = 0; k < 4; ++k) count = std::max(count, cluster_corner_index(c, q, k) + 1);
    vertices += count;
    vertex_bits += uint64_t(count) * c.stride;
    index_bits += 4 * uint64_t(quads) * c.index_width;
  }
  const double triangles = double(std::max<uint64_t>(1, scene.header().triangle_count));
  uint64_t material_bytes = 0;
  for (const SectionInfo& s : scene.sections())
    if (s.entry.type == uint32_t(SectionType::ClusterMaterials)) material_bytes = s.entry.size;
  return {{"clusters", v.leaf_count},
          {"vertices", vertices},
          {"vertices_per_triangle", double(vertices) / triangles},
          {"vertex_bytes", double(vertex_bits) / 8},
          {"index_bytes", double(index_bits) / 8},
          {"header_bytes", double(v.leaf_count) * (sizeof(ClusterHeader) + sizeof(uint32_t))},
          {"node_bytes", double(v.node_pair_count) * sizeof(WideNodeQ8)},
          {"material_bytes", double(material_bytes)}};
}

namespace {

const char* mode_name(const FileHeader& h) {
  return (h.feature_flags & kFeatureInstances)    ? "instanced"
         : (h.feature_flags & kFeatureWatertight) ? "watertight"
         : (h.feature_flags & kFeatureQuantized)  ? "paper"
                                                  : "float";
}

// An instanced scene's objects and what its instances cost beyond them.
void instanced_parts(const Scene& scene, nlohmann::json& j) {
  std::vector<uint64_t> uses(scene.object_count(), 0);
  for (uint32_t i = 0; i < scene.instance_count(); ++i) ++uses[scene.instance(i).object];
  nlohmann::json objects = nlohmann::json::array();
  uint64_t object_bytes = 0;
  for (uint32_t k = 0; k < scene.object_count(); ++k) {
    const FileHeader& o = scene.object(k).header;
    object_bytes += o.file_size;
    objects.push_back({{"version", std::to_string(o.version_major) + "." + std::to_string(o.version_minor)},
                       {"mode", mode_name(o)},
                       {"tree", (o.feature_flags & kFeatureWideNodes) ? "wide" : "pairs"},
                       {"triangles", o.triangle_count},
                       {"bytes", o.file_size},
                       {"bytes_per_triangle", o.triangle_count ? double(o.file_size) / double(o.triangle_count) : 0.0},
                       {"instances", uses[k]}});
  }
  j["instances"] = scene.instance_count();
  j["objects"] = objects;
  j["object_bytes"] = object_bytes;
  // Everything but the objects themselves: records, tree, table, header, metadata and padding.
  j["bytes_per_instance"] = double(scene.file_size() - object_bytes) / double(scene.instance_count());
}

}  // namespace

nlohmann::json scene_info(const Scene& scene, const std::string& file) {
    const FileHeader& h = scene.header();
    nlohmann::json j;
    j["file"] = file;
    j["version"] = std::to_string(h.version_major) + "." + std::to_string(h.version_minor);
    j["mode"] = mode_name(h);
    j["bytes_total"] = scene.file_size();
    j["triangles"] = h.triangle_count;
    j["bytes_per_triangle"] = h.triangle_count ? double(scene.file_size()) / double(h.triangle_count) : 0.0;
    j["primitives"] = h.primitive_count;
    const bool wide = (h.feature_flags & kFeatureWideNodes) != 0;
    j["tree"] = wide ? "wide" : "pairs";
    j[wide ? "wide_nodes" : "node_pairs"] = h.node_pair_count;
    j["leaves"] = h.leaf_count;
    j["max_leaf_primitives"] = h.max_leaf_primitives;
    j["tree_depth"] = h.tree_depth;
    j["scene_min"] = {h.scene_min[0], h.scene_min[1], h.scene_min[2]};
    j["scene_max"] = {h.scene_max[0], h.scene_max[1], h.scene_max[2]};
    if (h.feature_flags & kFeatureQuantized) {
      j["box_grid_origin"] = {h.box_grid_origin[0], h.box_grid_origin[1], h.box_grid_origin[2]};
      j["box_grid_step"] = h.box_grid_step;
    }
    const SceneView& v = scene.view();
    const int frame_exponent = v.framed ? std::ilogb(v.frame_to_world) : 0;
    if (v.framed)
      j["frame"] = {{"origin", {v.frame_origin[0], v.frame_origin[1], v.frame_origin[2]}}, {"exponent", frame_exponent}};
    nlohmann::json sections = nlohmann::json::array();
    for (const SectionInfo& s : scene.sections())
      sections.push_back({{"type", section_type_name(s.entry.type)},
                          {"required", bool(s.entry.flags & kSectionRequired)},
                          {"offset", s.entry.offset},
                          {"size", s.entry.size},
                          {"purpose", section_purpose(s.entry.type)}});
    j["sections"] = sections;
    if (v.cluster_headers) j["clusters"] = cluster_parts(scene);
    if (scene.instanced()) instanced_parts(scene, j);
    const std::string meta = scene.metadata();
    if (!meta.empty()) j["metadata"] = nlohmann::json::parse(meta, nullptr, false);
  return j;
}

}  // namespace qbvh16::tools
