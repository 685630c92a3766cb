// scene_view.h - a loaded file seen through typed pointers, as the traversal reads it.
//
// Plain data, no ownership: the CPU runtime points it into its file buffer, the CUDA runtime
// into device memory. Filled only by check_file() (file_check.h), which is what makes it safe
// for the traversal to follow indices without bounds checks.
#pragma once

#include <cstdint>

#include "qbvh16/detail/format.h"

namespace qbvh16 {

struct SceneView {
  bool instanced = false;                     // an instanced scene (1.5): only pairs_f32 is set,
                                              // the tree over its instances (InstancedView)
  bool quantized = false;
  bool watertight = false;                    // with quantized: lattice decode
  uint32_t node_pair_count = 0;
  uint32_t leaf_count = 0;
  uint64_t primitive_count = 0;
  float grid_origin[3] = {0, 0, 0};
  float grid_step = 0;
  const NodePairQ16* pairs_q16 = nullptr;     // quantized mode without wide nodes
  const WideNodeQ8* wide_nodes = nullptr;     // watertight with wide nodes (node_pair_count of them)
  const LeafDecodeQ16* leaf_decode = nullptr;  // quantized mode
  const QuadQ16* quads = nullptr;              // quantized mode
  const VertexLattice* lattice = nullptr;              // watertight mode
  const LeafDecodeLattice* leaf_lattice = nullptr;     // watertight mode (leaf_decode is null)
  const uint32_t* leaf_high_begin = nullptr;           // watertight with precise leaves, else null
  const QuadQ16* quads_high = nullptr;                 // watertight with precise leaves, else null
  const ClusterHeader* cluster_headers = nullptr;      // clustered leaves (1.4; quads is null), else null
  const uint32_t* cluster_data = nullptr;              // clustered leaves: their index and vertex words
  const NodePairF32* pairs_f32 = nullptr;     // float mode
  const TriangleF32* triangles = nullptr;      // float mode
  const uint32_t* leaf_begin = nullptr;        // both modes, leaf_count + 1 entries
  // Materials, for shading (hit_material, decode.h), not read by the traversal: MaterialIds
  // (per primitive) or, in a clustered file, ClusterMaterials; both null in a one-material scene.
  const uint32_t* material_ids = nullptr;
  const uint32_t* cluster_materials = nullptr;
  // Scene frame (kFeatureFrame): world = frame_origin + frame_to_world * local. Held by value,
  // so a device copy of the view needs no extra upload.
  bool framed = false;
  double frame_origin[3] = {0, 0, 0};
  double frame_to_local = 1.0;  // 2^-exponent
  double frame_to_world = 1.0;  // 2^exponent
};

// An instanced scene (format 1.5), as the two-level traversal reads it: the float tree over the
// instances (NodePairsF32, leaf i = instance i), the instances, and one SceneView for each
// object, in ObjectTable's order. Plain data like SceneView: the CPU runtime points it into its
// file buffer and its own array of object views, the CUDA runtime into device memory.
struct InstancedView {
  uint32_t node_pair_count = 0;
  uint32_t instance_count = 0;
  uint32_t object_count = 0;
  const NodePairF32* pairs = nullptr;
  const InstanceRecord* instances = nullptr;
  const SceneView* objects = nullptr;
};

}  // namespace qbvh16
