// encoded_scene.h - a scene in the form of the file's sections, ready to be written.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "qbvh16/detail/format.h"

namespace qbvh16::compiler {

enum class Mode {
  Paper,  // quantized: Q16 boxes on a global grid, Q16 quads per leaf (the paper's method)
  Float,  // uncompressed: float boxes and float triangles (the paper's baseline)
  Watertight,  // quantized like Paper, vertices on one global lattice: shared vertices agree
};

inline bool is_quantized(Mode m) { return m != Mode::Float; }

struct EncodedScene {
  Mode mode = Mode::Paper;
  double scene_min[3] = {0, 0, 0};
  double scene_max[3] = {0, 0, 0};
  uint64_t triangle_count = 0;
  float grid_origin[3] = {0, 0, 0};  // quantized modes
  float grid_step = 0;               // quantized modes
  uint32_t max_leaf_primitives = 0;  // largest leaf actually written
  uint32_t tree_depth = 0;           // pair levels
  bool framed = false;               // every coordinate below is in frame's local space
  SceneFrame frame{};

  std::vector<NodePairQ16> pairs_q16;         // paper mode, and watertight without wide nodes
  std::vector<WideNodeQ8> wide_nodes;         // watertight with wide nodes (format 1.3)
  std::vector<LeafDecodeQ16> leaf_decode;     // paper mode
  VertexLattice lattice{};                    // watertight mode
  std::vector<LeafDecodeLattice> leaf_lattice;  // watertight mode
  std::vector<uint32_t> leaf_high_begin;      // watertight under a budget; empty if no precise leaf
  std::vector<QuadQ16> quads_high;            // high offset halves of the precise leaves' quads
  std::vector<QuadQ16> quads;                 // paper and watertight mode, unless clustered
  std::vector<ClusterHeader> cluster_headers;  // clustered leaves (format 1.4), per leaf
  std::vector<uint32_t> cluster_data;          // their index and vertex words, then two 0 words
  std::vector<uint32_t> cluster_materials;     // their materials, if several (then no material_ids)
  std::vector<NodePairF32> pairs_f32;         // float mode
  std::vector<TriangleF32> triangles;         // float mode
  std::vector<uint32_t> leaf_begin;           // leaf_count + 1 entries
  std::vector<uint32_t> material_ids;         // per primitive; empty for a one-material scene
  std::vector<uint32_t> triangle_materials;   // instead, for clusters: 2 a primitive (encode_clusters)
  std::vector<uint32_t> source_triangle_ids;  // per hit id; empty unless asked for (--keep-ids)
  std::string metadata;                       // JSON; empty for none

  bool clustered() const { return !cluster_headers.empty(); }
  uint64_t primitive_count() const {
    if (clustered()) return leaf_begin.back();
    return is_quantized(mode) ? quads.size() : triangles.size();
  }
  uint64_t leaf_count() const { return leaf_begin.empty() ? 0 : leaf_begin.size() - 1; }
  bool wide() const { return !wide_nodes.empty(); }
  // The header's node_pair_count: pairs, or wide nodes in a file with them.
  uint64_t node_pair_count() const {
    return wide() ? wide_nodes.size() : is_quantized(mode) ? pairs_q16.size() : pairs_f32.size();
  }
};

}  // namespace qbvh16::compiler
