// decode.h - the normative decode of quantized boxes and vertices (spec/qbvh16.md, "Decode").
//
// Each formula is one product rounded to float and one sum rounded to float; never fused.
#pragma once

#include <cstdint>
#include <cstring>

#include "qbvh16/detail/format.h"
#include "qbvh16/detail/host_device.h"
#include "qbvh16/detail/scene_view.h"

namespace qbvh16 {

// Box grid coordinate: origin + float(q) * step. Monotone in q, which is what lets the writer
// round boxes outward by picking the right q.
// Written over a float type F so that the CPU's wide-node box test (lanes4.h) decodes four
// boxes with each lane's arithmetic the same as here; q_value is float(q), which is exact.
template <class F>
QBVH16_HD F decode_box_coordinate(F origin, F step, F q_value) {
  const F offset = q_value * step;
  return origin + offset;
}

QBVH16_HD float decode_box_coordinate(float origin, float step, uint16_t q) {
  return decode_box_coordinate<float>(origin, step, static_cast<float>(q));
}

QBVH16_HD void decode_box(const BoxQ16& box, const float origin[3], float step, float lo[3],
                          float hi[3]) {
  for (int a = 0; a < 3; ++a) {
    lo[a] = decode_box_coordinate(origin[a], step, box.lo[a]);
    hi[a] = decode_box_coordinate(origin[a], step, box.hi[a]);
  }
}

// Wide nodes (1.3): the scale 2^exponent of a node's frame, made from its bits, so it is exact
// and the same everywhere (exponent in kMinWideExponent..kMaxWideExponent, a normal float). A
// child's coordinate is then decode_box_coordinate(origin, wide_scale(exponent), float(q)).
QBVH16_HD float wide_scale(int8_t exponent) {
  const uint32_t bits = uint32_t(int32_t(exponent) + 127) << 23;
  float scale;
  memcpy(&scale, &bits, sizeof scale);
  return scale;
}

// Slot c of a wide node: the node index of its child when the slot is inner (bit c of
// inner_mask): child_base plus the inner slots before c (format.h).
QBVH16_HD uint32_t wide_inner_child(const WideNodeQ8& n, uint32_t c) {
  const uint32_t before = n.inner_mask & ((1u << c) - 1u);
#if defined(__CUDA_ARCH__)
  return n.child_base + uint32_t(__popc(before));
#else
  // Eight bits counted in three steps: __builtin_popcount is a library call on an x86-64
  // without POPCNT, the baseline the runtime compiles for.
  uint32_t x = before - ((before >> 1) & 0x55u);
  x = (x & 0x33u) + ((x >> 2) & 0x33u);
  return n.child_base + ((x + (x >> 4)) & 0x0Fu);
#endif
}

// Where leaf slot c's quads start in the node's group: the quads of the slots before it
// (inner and empty slots count 0). Over the constant slots, so a GPU keeps the node in registers.
QBVH16_HD uint32_t wide_leaf_offset(const WideNodeQ8& n, uint32_t c) {
  uint32_t offset = 0;
  QBVH16_UNROLL
  for (uint32_t k = 0; k < kWideNodeWidth; ++k) offset += k < c ? uint32_t(n.leaf_meta[k]) : 0u;
  return offset;
}

// Slot c's decoded box. (The traversal decodes a node's slots by the same formula, several at
// once over a lane type.)
QBVH16_HD void decode_wide_box(const WideNodeQ8& n, uint32_t c, float lo[3], float hi[3]) {
  for (int a = 0; a < 3; ++a) {
    const float scale = wide_scale(n.exponent[a]);
    lo[a] = decode_box_coordinate<float>(n.origin[a], scale, static_cast<float>(n.lo[a][c]));
    hi[a] = decode_box_coordinate<float>(n.origin[a], scale, static_cast<float>(n.hi[a][c]));
  }
}

// Quantized vertex coordinate: centre + float(q) * scale. float(q) is exact for 16-bit q.
// Over a float type F as decode_box_coordinate, for the CPU's four-corner decode.
template <class F>
QBVH16_HD F decode_vertex_coordinate(F centre, F scale, F q_value) {
  const F offset = q_value * scale;
  return centre + offset;
}

QBVH16_HD float decode_vertex_coordinate(float centre, float scale, int16_t q) {
  return decode_vertex_coordinate<float>(centre, scale, static_cast<float>(q));
}

QBVH16_HD void decode_vertex(const LeafDecodeQ16& leaf, const int16_t q[3], float out[3]) {
  for (int a = 0; a < 3; ++a) out[a] = decode_vertex_coordinate(leaf.centre[a], leaf.scale, q[a]);
}

// Watertight mode: lattice coordinate, then world coordinate. The product by a power of two
// is exact and float(n) is exact for |n| <= 2^24, so the result depends on n alone: every leaf
// holding a vertex computes the same bits.
// Over a float type F as decode_box_coordinate, for the CPU's four-corner decode: n_value is
// float(n) of the lattice coordinate n.
template <class F>
QBVH16_HD F decode_lattice_value(F origin, F step, F n_value) {
  const F scaled = n_value * step;
  return origin + scaled;
}

QBVH16_HD float decode_lattice_coordinate(const VertexLattice& lattice, const LeafDecodeLattice& leaf, int axis,
                                          int16_t q) {
  const int32_t n = leaf.base[axis] + int32_t(q) * (int32_t(1) << leaf.shift);
  return decode_lattice_value<float>(lattice.origin[axis], lattice.step, static_cast<float>(n));
}

QBVH16_HD void decode_lattice_vertex(const VertexLattice& lattice, const LeafDecodeLattice& leaf,
                                     const int16_t q[3], float out[3]) {
  for (int a = 0; a < 3; ++a) out[a] = decode_lattice_coordinate(lattice, leaf, a, q[a]);
}

// A precise leaf's vertex: 32-bit offsets split into a low and a high 16-bit half (format.h).
QBVH16_HD void decode_precise_lattice_vertex(const VertexLattice& lattice, const LeafDecodeLattice& leaf,
                                             const int16_t low[3], const int16_t high[3], float out[3]) {
  for (int a = 0; a < 3; ++a) {
    const uint32_t bits = uint32_t(uint16_t(high[a])) << 16 | uint32_t(uint16_t(low[a]));
    const int32_t offset = int32_t(bits);
    const int32_t n = leaf.base[a] + offset * (int32_t(1) << leaf.shift);
    const float scaled = static_cast<float>(n) * lattice.step;
    out[a] = lattice.origin[a] + scaled;
  }
}

// A stored quad is a lone triangle when v3 repeats v2.
QBVH16_HD bool is_lone_triangle(const QuadQ16& quad) {
  return quad.v[3][0] == quad.v[2][0] && quad.v[3][1] == quad.v[2][1] &&
         quad.v[3][2] == quad.v[2][2];
}

// --- Clustered leaves (1.4, format.h) ---

// A ClusterHeader's fields (format.h gives their bits).
QBVH16_HD constexpr uint32_t cluster_base(const ClusterHeader& h, int a) { return h.axis[a] & 0x00FFFFFFu; }
QBVH16_HD constexpr uint32_t cluster_width(const ClusterHeader& h, int a) { return (h.axis[a] >> 24) & 0x1Fu; }
QBVH16_HD constexpr uint32_t cluster_packed(const ClusterHeader& h) {
  return (h.axis[0] >> 29) | (h.axis[1] >> 29) << 3 | (h.axis[2] >> 29) << 6;
}
QBVH16_HD constexpr uint32_t cluster_shift(const ClusterHeader& h) { return cluster_packed(h) & 0xFu; }
QBVH16_HD constexpr uint32_t cluster_index_width(const ClusterHeader& h) { return (cluster_packed(h) >> 4) & 0xFu; }
// The header of these fields (each in range; make_cluster_header does not check).
QBVH16_HD constexpr ClusterHeader make_cluster_header(const uint32_t base[3], const uint32_t width[3], uint32_t shift,
                                            uint32_t index_width, uint32_t data_begin) {
  const uint32_t packed = shift | index_width << 4;
  ClusterHeader h{};
  for (int a = 0; a < 3; ++a) h.axis[a] = base[a] | width[a] << 24 | ((packed >> (3 * a)) & 7u) << 29;
  h.data_begin = data_begin;
  return h;
}
// The bits that hold x (0 for 0): a cluster field's width is that of its largest value, a
// cluster's index width that of its vertex count - 1, at least 1 (the reference writer's rule).
QBVH16_HD constexpr uint32_t bit_length(uint32_t x) {
  uint32_t bits = 0;
  for (; x != 0; x >>= 1) ++bits;
  return bits;
}
QBVH16_HD constexpr uint32_t cluster_index_width_for(uint32_t vertices) {
  return vertices > 2 ? bit_length(vertices - 1) : 1u;
}

// Words of a cluster's index stream: 4 indices of index_width bits per quad, whole words.
QBVH16_HD constexpr uint64_t cluster_index_words(uint64_t quads, uint32_t index_width) {
  return (4 * quads * index_width + 31) / 32;
}


// Bits bit, bit + 1, ... of the word stream `words` in the low bits of the result: at least 57
// of them (above those, other bits of the stream). The CPU reads the eight bytes from the one
// holding the first bit; the GPU, which loads whole aligned words, the three words from the one
// holding it. Either way the 57 bits are the stream's, so both decode the same integers; the
// reads stay inside ClusterData through its padding (kClusterPadWords).
QBVH16_HD uint64_t cluster_window(const uint32_t* words, uint32_t bit) {
#if defined(__CUDA_ARCH__)
  // Two funnel shifts: bits [bit, bit + 32) and [bit + 32, bit + 64) of the stream.
  const uint32_t* w = words + (bit >> 5);
  const uint32_t offset = bit & 31u;
  const uint32_t w1 = w[1];
  return uint64_t(__funnelshift_r(w[0], w1, offset)) | uint64_t(__funnelshift_r(w1, w[2], offset)) << 32;
#else
  uint64_t window;
  memcpy(&window, reinterpret_cast<const uint8_t*>(words) + (bit >> 3), sizeof window);  // little-endian
  return window >> (bit & 7u);
#endif
}

// The `width`-bit field (width <= 57) at bit `bit` of the stream.
QBVH16_HD uint32_t low_bits(uint64_t window, uint32_t width) { return uint32_t(window & ((uint64_t(1) << width) - 1u)); }
QBVH16_HD uint32_t cluster_field(const uint32_t* words, uint32_t bit, uint32_t width) {
  return low_bits(cluster_window(words, bit), width);
}

// What decoding one cluster's quads needs, read once from its header.
struct ClusterDecode {
  const uint32_t* indices;   // its index stream
  const uint32_t* vertices;  // its vertex stream
  uint32_t base[3];
  uint32_t width[3];
  uint32_t stride;           // bits per vertex: width[0] + width[1] + width[2]
  uint32_t shift;
  uint32_t index_width;
};

QBVH16_HD ClusterDecode cluster_decode(const ClusterHeader& h, const uint32_t* data, uint32_t quads) {
  ClusterDecode c;
  c.indices = data + h.data_begin;
  c.index_width = cluster_index_width(h);
  c.vertices = c.indices + cluster_index_words(quads, c.index_width);
  c.shift = cluster_shift(h);
  c.stride = 0;
  for (int a = 0; a < 3; ++a) {
    c.base[a] = cluster_base(h, a);
    c.width[a] = cluster_width(h, a);
    c.stride += c.width[a];
  }
  return c;
}

// Index k (0..3) of the cluster's quad j (its position in the leaf).
QBVH16_HD uint32_t cluster_corner_index(const ClusterDecode& c, uint32_t j, uint32_t k) {
  return cluster_field(c.indices, (4 * j + k) * c.index_width, c.index_width);
}

// The four indices of quad j, from one read (4 * index_width <= 36 bits).
QBVH16_HD void cluster_corner_indices(const ClusterDecode& c, uint32_t j, uint32_t index[4]) {
  const uint64_t window = cluster_window(c.indices, 4 * j * c.index_width);
  QBVH16_UNROLL
  for (uint32_t k = 0; k < 4; ++k) index[k] = low_bits(window >> (k * c.index_width), c.index_width);
}

// Bits of a palette index for a palette of `count` materials (format.h, ClusterMaterials).
QBVH16_HD constexpr uint32_t cluster_palette_index_width(uint32_t count) {
  return count <= 2 ? 1u : count <= 4 ? 2u : count <= 16 ? 4u : 8u;
}
// A palette's first word: its size (bits 0..8), its materials' width (bits 9..13), and bit 14
// set where it holds an index a triangle (some quad joins two materials), clear for one a quad.
QBVH16_HD constexpr uint32_t make_cluster_palette_word(uint32_t count, uint32_t entry_width, bool per_triangle) {
  return count | entry_width << 9 | uint32_t(per_triangle) << 14;
}
QBVH16_HD constexpr uint32_t cluster_palette_count(uint32_t word) { return word & 0x1FFu; }
QBVH16_HD constexpr uint32_t cluster_palette_entry_width(uint32_t word) { return word >> 9 & 0x1Fu; }
QBVH16_HD constexpr uint32_t cluster_palette_per_triangle(uint32_t word) { return word >> 14 & 1u; }
QBVH16_HD constexpr uint32_t cluster_palette_reserved(uint32_t word) { return word >> 15; }
// Words of a palette's materials, `count` fields of `entry_width` bits.
QBVH16_HD constexpr uint64_t cluster_palette_entry_words(uint64_t count, uint32_t entry_width) {
  return (count * entry_width + 31) / 32;
}
// Words of a palette for `quads` quads: its first word, its materials, the indices (one a
// triangle, or one a quad).
QBVH16_HD constexpr uint64_t cluster_palette_words(uint64_t count, uint32_t entry_width, uint64_t quads,
                                                   bool per_triangle) {
  return 1 + cluster_palette_entry_words(count, entry_width) +
         ((per_triangle ? 2 : 1) * quads * cluster_palette_index_width(uint32_t(count)) + 31) / 32;
}
QBVH16_HD constexpr uint64_t cluster_palette_words(uint32_t head, uint64_t quads) {
  return cluster_palette_words(cluster_palette_count(head), cluster_palette_entry_width(head), quads,
                               cluster_palette_per_triangle(head) != 0);
}

// Triangle t's index into the palette at `palette` (its first word; format.h,
// ClusterMaterials): t = 2 j + k for triangle k of the cluster's quad j; a palette of an index a
// quad holds quad j's at j. An index is a power-of-two width, so it never straddles two words.
QBVH16_HD uint32_t cluster_palette_index(const uint32_t* palette, uint32_t t) {
  const uint32_t count = cluster_palette_count(palette[0]);
  const uint32_t width = cluster_palette_index_width(count);
  const uint32_t* indices = palette + 1 + cluster_palette_entry_words(count, cluster_palette_entry_width(palette[0]));
  const uint32_t bit = (t >> (1u - cluster_palette_per_triangle(palette[0]))) * width;
  return (indices[bit >> 5] >> (bit & 31u)) & ((1u << width) - 1u);
}

// Material i of the palette at `palette`: an entry_width-bit field at bit i * entry_width of
// the words after the first, which may straddle two of them; the second word is read only when
// it does, so no read passes the palette's last word.
QBVH16_HD uint32_t cluster_palette_entry(const uint32_t* palette, uint32_t i) {
  const uint32_t width = cluster_palette_entry_width(palette[0]);
  const uint32_t* entries = palette + 1;
  const uint32_t bit = i * width, word = bit >> 5, low = bit & 31u;
  uint32_t value = entries[word] >> low;
  if (low + width > 32) value |= entries[word + 1] << (32 - low);
  return value & ((1u << width) - 1u);  // width <= 31
}

// The material of triangle t (= 2 j + k, triangle k of quad j) of cluster `leaf`, from the
// ClusterMaterials words (checked by the reader: every entry, size and index in range).
QBVH16_HD uint32_t cluster_material(const uint32_t* materials, uint32_t leaf, uint32_t t) {
  const uint32_t entry = materials[leaf];
  if ((entry & kClusterPaletteFlag) == 0) return entry;
  const uint32_t* palette = materials + (entry & ~kClusterPaletteFlag);
  return cluster_palette_entry(palette, cluster_palette_index(palette, t));
}

// A quad whose index 3 repeats index 2 is a lone triangle.
QBVH16_HD bool is_lone_cluster_quad(const ClusterDecode& c, uint32_t j) {
  return cluster_corner_index(c, j, 3) == cluster_corner_index(c, j, 2);
}

// The lattice point of the cluster's vertex i: base + field << shift per axis, exact in uint32
// (the reader checked that it stays within kLatticeCells).
// A vertex of up to 57 bits (three fields of 19) comes from one read, a wider one field by field.
QBVH16_HD void cluster_lattice_point(const ClusterDecode& c, uint32_t i, int32_t n[3]) {
  uint32_t bit = i * c.stride;
  if (c.stride <= 57) {
    uint64_t window = cluster_window(c.vertices, bit);
    for (int a = 0; a < 3; ++a) {
      n[a] = int32_t(c.base[a] + (low_bits(window, c.width[a]) << c.shift));
      window >>= c.width[a];
    }
    return;
  }
  for (int a = 0; a < 3; ++a) {
    n[a] = int32_t(c.base[a] + (cluster_field(c.vertices, bit, c.width[a]) << c.shift));
    bit += c.width[a];
  }
}

// The world position of the cluster's vertex i: its lattice point decoded as every watertight
// vertex is (decode_lattice_value), so a lattice point decodes to the same bits everywhere.
QBVH16_HD void decode_cluster_vertex(const VertexLattice& lattice, const ClusterDecode& c, uint32_t i, float out[3]) {
  int32_t n[3];
  cluster_lattice_point(c, i, n);
  for (int a = 0; a < 3; ++a) out[a] = decode_lattice_value<float>(lattice.origin[a], lattice.step, static_cast<float>(n[a]));
}

// --- Through a checked file's SceneView (scene_view.h) ---

// Leaf `leaf`'s cluster (a clustered file).
QBVH16_HD ClusterDecode open_cluster(const SceneView& s, uint32_t leaf) {
  return cluster_decode(s.cluster_headers[leaf], s.cluster_data, s.leaf_begin[leaf + 1] - s.leaf_begin[leaf]);
}

// The step of a watertight leaf's offsets in lattice cells, as a power of two: 2^leaf_shift.
QBVH16_HD uint32_t leaf_shift(const SceneView& s, uint32_t leaf) {
  return s.cluster_headers ? cluster_shift(s.cluster_headers[leaf]) : s.leaf_lattice[leaf].shift;
}

// Where a leaf's high offset halves start, or kInvalidId for a 16-bit leaf (watertight mode).
QBVH16_HD uint32_t high_begin(const SceneView& s, uint32_t leaf) {
  return s.leaf_high_begin ? s.leaf_high_begin[leaf] : kInvalidId;
}

// Whether quad `prim` of leaf `leaf` is a lone triangle: v3 repeats v2, in both offset halves
// for a precise leaf.
QBVH16_HD bool is_lone_primitive(const SceneView& s, uint32_t leaf, uint32_t prim) {
  if (s.cluster_headers) return is_lone_cluster_quad(open_cluster(s, leaf), prim - s.leaf_begin[leaf]);
  if (!is_lone_triangle(s.quads[prim])) return false;
  const uint32_t high = s.watertight ? high_begin(s, leaf) : kInvalidId;
  return high == kInvalidId || is_lone_triangle(s.quads_high[high + (prim - s.leaf_begin[leaf])]);
}

// Corner k of quad `prim` of leaf `leaf`, decoded as the file's mode says: per-leaf cube
// (paper) or global lattice (watertight: 16-bit or precise leaf, or cluster). For code outside
// the traversal loop, which is specialised.
QBVH16_HD void decode_quad_vertex(const SceneView& s, uint32_t leaf, uint32_t prim, int k, float out[3]) {
  if (s.cluster_headers) {
    const ClusterDecode c = open_cluster(s, leaf);
    decode_cluster_vertex(*s.lattice, c, cluster_corner_index(c, prim - s.leaf_begin[leaf], uint32_t(k)), out);
    return;
  }
  const QuadQ16& quad = s.quads[prim];
  if (!s.watertight) {
    decode_vertex(s.leaf_decode[leaf], quad.v[k], out);
    return;
  }
  const uint32_t high = high_begin(s, leaf);
  if (high == kInvalidId)
    decode_lattice_vertex(*s.lattice, s.leaf_lattice[leaf], quad.v[k], out);
  else
    decode_precise_lattice_vertex(*s.lattice, s.leaf_lattice[leaf], quad.v[k],
                                  s.quads_high[high + (prim - s.leaf_begin[leaf])].v[k], out);
}

// The leaf holding primitive `prim` (< primitive_count): the last leaf whose first primitive is
// at most prim, by binary search of LeafPrimitiveBegin (every leaf holds at least one).
QBVH16_HD uint32_t leaf_of_primitive(const SceneView& s, uint32_t prim) {
  uint32_t lo = 0, hi = s.leaf_count;  // leaf_begin[lo] <= prim < leaf_begin[hi]
  while (hi - lo > 1) {
    const uint32_t mid = lo + (hi - lo) / 2;
    if (s.leaf_begin[mid] <= prim)
      lo = mid;
    else
      hi = mid;
  }
  return lo;
}

// The material of hit id `id` (< 2 * primitive_count quantized, < primitive_count float), for
// shading on either side: from MaterialIds, or the cluster's entry or palette; 0 in a scene of
// one material.
QBVH16_HD uint32_t hit_material(const SceneView& s, uint32_t id) {
  const uint32_t prim = s.quantized ? id / 2 : id;
  if (s.material_ids) return s.material_ids[prim];
  if (!s.cluster_materials) return 0;
  const uint32_t leaf = leaf_of_primitive(s, prim);  // clustered files are quantized: id = 2 prim + k
  return cluster_material(s.cluster_materials, leaf, 2 * (prim - s.leaf_begin[leaf]) + (id & 1u));
}

}  // namespace qbvh16
