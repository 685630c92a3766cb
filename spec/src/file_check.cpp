// file_check.cpp - structural checks of a .qbvh16 image (spec/qbvh16.md, "Reader checks").
//
// Written for hostile input: every size is checked before it is multiplied or added, every
// offset before it is dereferenced, and every loop is bounded by a count already checked
// against the file size.
#include "qbvh16/detail/file_check.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <string>

#include "qbvh16/detail/crc32.h"
#include "qbvh16/detail/decode.h"

namespace qbvh16 {
namespace {

std::string str(uint64_t v) { return std::to_string(v); }

bool is_known_type(uint32_t type) {
  return type >= uint32_t(SectionType::NodePairsQ16) && type <= kLastKnownSection;
}

struct Checker {
  const uint8_t* data;
  uint64_t size;
  FileCheck& out;

  void fail(std::string problem) { out.problems.push_back(std::move(problem)); }

  // The one section of each known type, or null.
  const SectionEntry* find(SectionType type) const {
    for (const SectionInfo& s : out.sections)
      if (s.entry.type == uint32_t(type)) return &s.entry;
    return nullptr;
  }

  // A required section of exactly count * element bytes.
  template <class T>
  const T* require(SectionType type, uint64_t count) {
    const SectionEntry* e = find(type);
    if (!e) {
      fail(std::string("missing required section ") + section_type_name(uint32_t(type)));
      return nullptr;
    }
    if (count > e->size / sizeof(T) || e->size != count * sizeof(T)) {
      fail(std::string("section ") + section_type_name(e->type) + " holds " + str(e->size) +
           " bytes, expected " + str(count) + " x " + str(sizeof(T)));
      return nullptr;
    }
    return reinterpret_cast<const T*>(data + e->offset);
  }

  void forbid(SectionType type, const char* mode) {
    if (find(type))
      fail(std::string("section ") + section_type_name(uint32_t(type)) + " has no place in a " +
           mode + " file");
  }

  bool read_header() {
    FileHeader& h = out.header;
    if (size < sizeof(FileHeader)) {
      fail("file is " + str(size) + " bytes, shorter than the " + str(sizeof(FileHeader)) +
           "-byte header");
      return false;
    }
    std::memcpy(&h, data, sizeof(FileHeader));
    if (std::memcmp(h.magic, kMagic, sizeof(kMagic)) != 0) {
      fail("not a qbvh16 file (wrong magic bytes)");
      return false;
    }
    if (h.version_major != kVersionMajor) {
      fail("format version " + str(h.version_major) + "." + str(h.version_minor) +
           " is not supported by this reader (major version " + str(kVersionMajor) + ")");
      return false;
    }
    if (h.header_size != sizeof(FileHeader)) {
      fail("header_size is " + str(h.header_size) + ", expected " + str(sizeof(FileHeader)));
      return false;
    }
    if (h.file_size != size)
      fail("header says the file has " + str(h.file_size) + " bytes, it has " + str(size) +
           " (truncated or padded)");
    const uint32_t unknown = h.feature_flags & kRequiredFeatureMask & ~kKnownRequiredFeatures;
    if (unknown) {
      char flags[16];
      std::snprintf(flags, sizeof flags, "0x%08x", unknown);
      fail(std::string("file needs unknown required features (flags ") + flags + ")");
      return false;
    }
    if (h.section_table_offset != sizeof(FileHeader)) {
      fail("section table offset " + str(h.section_table_offset) + ", expected " +
           str(sizeof(FileHeader)));
      return false;
    }
    const uint64_t table_bytes = uint64_t(h.section_count) * sizeof(SectionEntry);
    if (h.section_count > kMaxSections || table_bytes > size - sizeof(FileHeader)) {
      fail("section table of " + str(h.section_count) + " entries runs past the end of the file");
      return false;
    }
    const auto* table = reinterpret_cast<const SectionEntry*>(data + sizeof(FileHeader));
    if (h.reserved != 0) fail("header reserved field is not zero");
    if (header_checksum(h, table, h.section_count) != h.header_crc)
      fail("header checksum mismatch (header or section table damaged)");
    return true;
  }

  void read_sections() {
    const FileHeader& h = out.header;
    const auto* table = reinterpret_cast<const SectionEntry*>(data + sizeof(FileHeader));
    const uint64_t table_end = sizeof(FileHeader) + uint64_t(h.section_count) * sizeof(SectionEntry);
    uint64_t previous_end = table_end;
    for (uint32_t i = 0; i < h.section_count; ++i) {
      SectionEntry e;
      std::memcpy(&e, &table[i], sizeof e);
      const std::string name = std::string("section ") + str(i) + " (" + section_type_name(e.type) + ")";
      const bool known = is_known_type(e.type);
      if (e.offset % kSectionAlignment != 0) {
        fail(name + " offset " + str(e.offset) + " is not 64-byte aligned");
        continue;
      }
      if (e.offset > size || e.size > size - e.offset) {
        fail(name + " [" + str(e.offset) + ", +" + str(e.size) + ") runs past the end of the file");
        continue;
      }
      // Sections are stored in table order without overlap, after the table.
      if (e.offset < previous_end) {
        fail(name + " overlaps the header, the table or the previous section");
        continue;
      }
      previous_end = e.offset + e.size;
      if (!known) {
        if (e.flags & kSectionRequired)
          fail(name + ": unknown section type " + str(e.type) + " is marked required");
        out.sections.push_back(SectionInfo{e, false});
        continue;
      }
      bool duplicate = false;
      for (const SectionInfo& s : out.sections) duplicate = duplicate || s.entry.type == e.type;
      if (duplicate) {
        fail(name + " appears twice");
        continue;
      }
      if (options_verify && crc32(data + e.offset, e.size) != e.crc32) {
        fail(name + " checksum mismatch (payload damaged)");
      }
      out.sections.push_back(SectionInfo{e, true});
    }
  }

  bool options_verify = true;

  // The tree: each pair and leaf referenced exactly once, children after parents, so that a
  // single forward pass finds every depth and no cycle can exist.
  template <class Pair>
  void check_tree(const Pair* pairs) {
    const FileHeader& h = out.header;
    std::vector<uint8_t> depth(h.node_pair_count, 0);  // 0 = not referenced (yet)
    std::vector<uint8_t> leaf_seen(h.leaf_count, 0);
    depth[0] = 1;
    uint32_t max_depth = 1;
    size_t reported = out.problems.size();
    auto fail_limited = [&](std::string p) {
      if (out.problems.size() < reported + 20) fail(std::move(p));
    };
    for (uint32_t i = 0; i < h.node_pair_count; ++i) {
      if (depth[i] == 0) {
        fail_limited("node pair " + str(i) + " is not referenced by any node");
        continue;
      }
      for (int c = 0; c < 2; ++c) {
        const NodeInfo info = pairs[i].info[c];
        const std::string where = "node pair " + str(i) + " child " + str(c);
        if (info == kEmptyNode) {
          if (!(i == 0 && c == 1 && h.node_pair_count == 1 && h.leaf_count == 1))
            fail_limited(where + " is empty (only a one-leaf scene may have an empty child)");
          continue;
        }
        const uint32_t index = info & kNodeIndexMask;
        if (info & kLeafBit) {
          if (index >= h.leaf_count) {
            fail_limited(where + " references leaf " + str(index) + " of " + str(h.leaf_count));
          } else if (leaf_seen[index]++) {
            fail_limited(where + " references leaf " + str(index) + " a second time");
          }
        } else if (index <= i || index >= h.node_pair_count) {
          fail_limited(where + " references pair " + str(index) +
                       " (must be after pair " + str(i) + " and below " + str(h.node_pair_count) + ")");
        } else if (depth[index] != 0) {
          fail_limited(where + " references pair " + str(index) + " a second time");
        } else if (depth[i] >= kMaxTreeDepth) {
          fail_limited(where + " is deeper than the limit of " + str(kMaxTreeDepth) + " levels");
        } else {
          depth[index] = uint8_t(depth[i] + 1);
          if (depth[index] > max_depth) max_depth = depth[index];
        }
      }
    }
    for (uint32_t l = 0; l < h.leaf_count; ++l) {
      if (!leaf_seen[l]) {
        fail_limited("leaf " + str(l) + " is not referenced by any node");
        break;
      }
    }
    if (out.problems.size() == reported && max_depth != h.tree_depth)
      fail("header tree_depth is " + str(h.tree_depth) + ", the tree has " + str(max_depth));
  }

  // The wide tree (1.3): each node referenced once, its inner children after it, depth within
  // the limit; each leaf (group) referenced by one node, whose leaf slots hold each of its
  // quads exactly once; frames finite, exponents in range, boxes not inverted.
  void check_wide_tree(const WideNodeQ8* nodes, const uint32_t* begin) {
    const FileHeader& h = out.header;
    std::vector<uint8_t> depth(h.node_pair_count, 0);  // 0 = not referenced (yet)
    std::vector<uint8_t> leaf_seen(h.leaf_count, 0);
    depth[0] = 1;
    uint32_t max_depth = 1;
    for (uint32_t i = 0; i < h.node_pair_count; ++i) {
      const WideNodeQ8& n = nodes[i];
      const std::string where = "wide node " + str(i);
      if (depth[i] == 0) return fail(where + " is not referenced by any node");
      bool frame_ok = true;
      for (int a = 0; a < 3; ++a)
        frame_ok = frame_ok && std::isfinite(n.origin[a]) && n.exponent[a] >= kMinWideExponent;
      if (!frame_ok) return fail(where + " has a non-finite origin or an exponent below " + std::to_string(kMinWideExponent));
      uint32_t inner = 0, covered = 0, children = 0;
      const bool has_group = n.group != kInvalidId;
      const uint32_t group_size = has_group && n.group < h.leaf_count ? begin[n.group + 1] - begin[n.group] : 0;
      for (uint32_t c = 0; c < kWideNodeWidth; ++c) {
        const bool is_inner = (n.inner_mask >> c) & 1u;
        const uint32_t meta = n.leaf_meta[c];
        if (!is_inner && meta == 0) continue;  // empty slot
        ++children;
        const std::string child = where + " child " + str(c);
        if (n.lo[0][c] > n.hi[0][c] || n.lo[1][c] > n.hi[1][c] || n.lo[2][c] > n.hi[2][c])
          return fail(child + " has an inverted box");
        if (is_inner) {
          if (meta != 0) return fail(child + " is inner and has leaf bits");
          const uint64_t index = uint64_t(n.child_base) + inner++;
          if (index <= i || index >= h.node_pair_count)
            return fail(child + " references node " + str(index) + " (must be after " + str(i) + " and below " +
                        str(h.node_pair_count) + ")");
          if (depth[index] != 0) return fail(child + " references node " + str(index) + " a second time");
          if (depth[i] >= kMaxTreeDepth) return fail(child + " is deeper than the limit of " + str(kMaxTreeDepth) + " levels");
          depth[index] = uint8_t(depth[i] + 1);
          max_depth = std::max<uint32_t>(max_depth, depth[index]);
          continue;
        }
        if (meta > kMaxWideLeafPrimitives)
          return fail(child + " is a leaf of " + str(meta) + " quads, more than " + str(kMaxWideLeafPrimitives));
        if (!has_group || n.group >= h.leaf_count)
          return fail(child + " is a leaf, but the node's group " + str(n.group) + " is not a leaf of the file");
        covered += meta;  // slots take the group's quads one after another (wide_leaf_offset)
      }
      if (children == 0) return fail(where + " has no children");
      if (has_group) {
        if (n.group >= h.leaf_count) return fail(where + " names leaf " + str(n.group) + " of " + str(h.leaf_count));
        if (leaf_seen[n.group]++) return fail(where + " names leaf " + str(n.group) + ", which another node has");
        if (covered != group_size)
          return fail(where + ": its leaf children hold " + str(covered) + " quads, leaf " + str(n.group) + " has " +
                      str(group_size));
      }
    }
    for (uint32_t l = 0; l < h.leaf_count; ++l)
      if (!leaf_seen[l]) return fail("leaf " + str(l) + " is not referenced by any wide node");
    if (max_depth != h.tree_depth) fail("header tree_depth is " + str(h.tree_depth) + ", the tree has " + str(max_depth));
  }

  void check_leaf_ranges(const uint32_t* begin) {
    const FileHeader& h = out.header;
    if (begin[0] != 0) fail("leaf 0 does not start at primitive 0");
    if (begin[h.leaf_count] != h.primitive_count)
      fail("leaves end at primitive " + str(begin[h.leaf_count]) + ", the file has " +
           str(h.primitive_count));
    for (uint32_t l = 0; l < h.leaf_count; ++l) {
      if (begin[l + 1] <= begin[l] || begin[l + 1] - begin[l] > h.max_leaf_primitives) {
        fail("leaf " + str(l) + " holds primitives [" + str(begin[l]) + ", " + str(begin[l + 1]) +
             "): each leaf holds 1.." + str(h.max_leaf_primitives));
        return;
      }
    }
  }

  void check_counts() {
    const FileHeader& h = out.header;
    if (h.node_pair_count == 0 || h.node_pair_count > kMaxNodePairs)
      fail("node_pair_count " + str(h.node_pair_count) + " is out of range");
    if (h.leaf_count == 0 || h.leaf_count > kMaxLeaves)
      fail("leaf_count " + str(h.leaf_count) + " is out of range");
    if (h.primitive_count == 0 || h.primitive_count > kMaxPrimitives)
      fail("primitive_count " + str(h.primitive_count) + " is out of range");
    const uint32_t max_leaf = max_leaf_primitives_limit((h.feature_flags & kFeatureWideNodes) != 0);
    if (h.max_leaf_primitives == 0 || h.max_leaf_primitives > max_leaf)
      fail("max_leaf_primitives " + str(h.max_leaf_primitives) + " is out of range 1.." + str(max_leaf));
    if (h.tree_depth == 0 || h.tree_depth > kMaxTreeDepth)
      fail("tree_depth " + str(h.tree_depth) + " is out of range 1.." + str(kMaxTreeDepth));
    // A binary tree with L leaves has L - 1 inner nodes, stored as L - 1 pairs (the root's
    // children are pair 0); a one-leaf scene still stores pair 0. (A wide tree's node count
    // is checked with its structure.)
    const uint64_t expected_pairs = h.leaf_count > 1 ? uint64_t(h.leaf_count) - 1 : 1;
    if (!(h.feature_flags & kFeatureWideNodes) && h.node_pair_count != expected_pairs)
      fail("a tree of " + str(h.leaf_count) + " leaves has " + str(expected_pairs) +
           " node pairs, the header says " + str(h.node_pair_count));
    for (int a = 0; a < 3; ++a)
      if (!(h.scene_min[a] <= h.scene_max[a]) || !std::isfinite(h.scene_min[a]) ||
          !std::isfinite(h.scene_max[a]))
        fail("scene bounds are not a finite box");
  }

  void check_quantized() {
    const FileHeader& h = out.header;
    SceneView& v = out.view;
    v.quantized = true;
    if (!(h.box_grid_step > 0.0f) || !std::isfinite(h.box_grid_step))
      fail("box grid step is not a positive finite number");
    for (int a = 0; a < 3; ++a)
      if (!std::isfinite(h.box_grid_origin[a])) fail("box grid origin is not finite");
    forbid(SectionType::NodePairsF32, "quantized");
    forbid(SectionType::TrianglesF32, "quantized");
    v.watertight = (h.feature_flags & kFeatureWatertight) != 0;
    const bool wide = (h.feature_flags & kFeatureWideNodes) != 0;
    if (wide && !v.watertight) fail("the wide-nodes feature needs the watertight one");
    if (wide) {
      forbid(SectionType::NodePairsQ16, "wide-node");
      v.wide_nodes = require<WideNodeQ8>(SectionType::WideNodesQ8, h.node_pair_count);
    } else {
      forbid(SectionType::WideNodesQ8, "pair-tree (kFeatureWideNodes clear)");
      v.pairs_q16 = require<NodePairQ16>(SectionType::NodePairsQ16, h.node_pair_count);
    }
    const bool have_nodes = wide ? v.wide_nodes != nullptr : v.pairs_q16 != nullptr;
    if (h.feature_flags & kFeatureClusters) {
      if (!wide) return fail("the clusters feature needs the wide-nodes one");
      forbid(SectionType::QuadsQ16, "clustered");
      forbid(SectionType::LeafDecodeQ16, "clustered");
      forbid(SectionType::LeafDecodeLattice, "clustered");
      forbid(SectionType::LeafWideBegin, "clustered");
      forbid(SectionType::QuadsHigh16, "clustered");
      v.lattice = require<VertexLattice>(SectionType::VertexLattice, 1);
      v.cluster_headers = require<ClusterHeader>(SectionType::ClusterHeaders, h.leaf_count);
      const SectionEntry* d = find(SectionType::ClusterData);
      if (!d) return fail("missing required section ClusterData");
      if (d->size % 4 != 0 || d->size < 4 * kClusterPadWords)
        return fail("section ClusterData holds " + str(d->size) + " bytes, not a whole number of words (at least " +
                    str(kClusterPadWords) + ")");
      if (d->size / 4 > uint64_t(UINT32_MAX))
        return fail("section ClusterData holds " + str(d->size / 4) + " words, more than 32-bit word indices reach");
      v.cluster_data = reinterpret_cast<const uint32_t*>(data + d->offset);
      cluster_words_ = d->size / 4;
      if (v.lattice) check_lattice(*v.lattice, nullptr, 0);
      return;
    }
    forbid(SectionType::ClusterHeaders, "quad-leaf (kFeatureClusters clear)");
    forbid(SectionType::ClusterData, "quad-leaf (kFeatureClusters clear)");
    v.quads = require<QuadQ16>(SectionType::QuadsQ16, h.primitive_count);
    if (v.watertight) {
      forbid(SectionType::LeafDecodeQ16, "watertight");
      v.lattice = require<VertexLattice>(SectionType::VertexLattice, 1);
      v.leaf_lattice = require<LeafDecodeLattice>(SectionType::LeafDecodeLattice, h.leaf_count);
      if (!have_nodes || !v.quads || !v.lattice || !v.leaf_lattice) return;
      check_lattice(*v.lattice, v.leaf_lattice, h.leaf_count);
      const SectionEntry* precise = find(SectionType::LeafWideBegin);
      const SectionEntry* high = find(SectionType::QuadsHigh16);
      if (bool(precise) != bool(high)) {
        fail("sections LeafWideBegin and QuadsHigh16 come together or not at all");
        return;
      }
      if (precise) {
        v.leaf_high_begin = require<uint32_t>(SectionType::LeafWideBegin, h.leaf_count);
        v.quads_high = reinterpret_cast<const QuadQ16*>(data + high->offset);
        if (!v.leaf_high_begin || high->size % sizeof(QuadQ16) != 0) {
          fail("section QuadsHigh16 is not a whole number of quads");
          return;
        }
        high_quads_ = high->size / sizeof(QuadQ16);
      }
    } else {
      forbid(SectionType::LeafWideBegin, "paper-mode");
      forbid(SectionType::QuadsHigh16, "paper-mode");
      forbid(SectionType::VertexLattice, "paper-mode");
      forbid(SectionType::LeafDecodeLattice, "paper-mode");
      v.leaf_decode = require<LeafDecodeQ16>(SectionType::LeafDecodeQ16, h.leaf_count);
      if (!v.pairs_q16 || !v.leaf_decode || !v.quads) return;
    }
    for (uint32_t l = 0; !v.watertight && l < h.leaf_count; ++l) {
      const LeafDecodeQ16& d = v.leaf_decode[l];
      bool finite = std::isfinite(d.scale) && d.scale > 0.0f;
      for (int a = 0; a < 3; ++a) finite = finite && std::isfinite(d.centre[a]);
      if (!finite) {
        fail("leaf " + str(l) + " has a non-finite centre or a scale that is not positive");
        break;
      }
    }
    for (uint32_t i = 0; v.pairs_q16 && i < h.node_pair_count; ++i)
      for (int c = 0; c < 2; ++c) {
        const BoxQ16& b = v.pairs_q16[i].box[c];
        if (v.pairs_q16[i].info[c] == kEmptyNode) continue;
        if (b.lo[0] > b.hi[0] || b.lo[1] > b.hi[1] || b.lo[2] > b.hi[2]) {
          fail("node pair " + str(i) + " child " + str(c) + " has an inverted box");
          return;
        }
      }
  }

  void check_lattice(const VertexLattice& lattice, const LeafDecodeLattice* leaves, uint32_t count) {
    int exponent = 0;
    const bool power_of_two = std::isfinite(lattice.step) && lattice.step > 0.0f &&
                              std::frexp(lattice.step, &exponent) == 0.5f;
    if (!power_of_two) fail("vertex lattice step is not a positive power of two");
    for (int a = 0; a < 3; ++a)
      if (!std::isfinite(lattice.origin[a])) fail("vertex lattice origin is not finite");
    for (uint32_t l = 0; l < count; ++l) {
      const LeafDecodeLattice& d = leaves[l];
      bool ok = d.shift <= kMaxLatticeShift;
      for (int a = 0; ok && a < 3; ++a)
        ok = d.base[a] >= -kMaxLatticeBase && d.base[a] <= kMaxLatticeBase &&
             d.base[a] % (int32_t(1) << d.shift) == 0;
      if (!ok) {
        fail("leaf " + str(l) + " has a lattice shift above " + str(kMaxLatticeShift) +
             " or a base out of range or off its step");
        return;
      }
    }
  }

  // Precise leaves, once the leaf ranges are known good: their high halves follow one another in
  // leaf order, cover QuadsHigh16 exactly, and keep every offset * 2^shift inside int32.
  void check_precise_leaves() {
    const SceneView& v = out.view;
    uint64_t next = 0;
    for (uint32_t l = 0; l < v.leaf_count; ++l) {
      const uint32_t w = v.leaf_high_begin[l];
      if (w == kInvalidId) continue;
      const uint32_t count = v.leaf_begin[l + 1] - v.leaf_begin[l];
      if (w != next || count > high_quads_ - next) {
        fail("leaf " + str(l) + ": 32-bit offsets at " + str(w) + " out of order or past QuadsHigh16");
        return;
      }
      const int64_t limit = (int64_t(1) << 30) >> v.leaf_lattice[l].shift;
      for (uint32_t i = 0; i < count; ++i)
        for (int k = 0; k < 4; ++k)
          for (int a = 0; a < 3; ++a) {
            const uint32_t bits = uint32_t(uint16_t(v.quads_high[w + i].v[k][a])) << 16 |
                                  uint16_t(v.quads[v.leaf_begin[l] + i].v[k][a]);
            const int64_t offset = int32_t(bits);
            if (offset > limit || offset < -limit) {
              fail("leaf " + str(l) + " has a 32-bit offset that overflows the lattice arithmetic");
              return;
            }
          }
      next += count;
    }
    if (next != high_quads_) fail("QuadsHigh16 holds " + str(high_quads_) + " quads, the precise leaves " + str(next));
  }

  // Per quad, once the leaf ranges are known good: 16-bit coordinates in [-32767, 32767] (a precise
  // leaf's low halves use all 16 bits), and the triangles as the traversal sees them
  // (is_lone_primitive) against the header's count.
  void check_quads() {
    const SceneView& v = out.view;
    uint64_t triangles = 0;
    for (uint32_t l = 0; l < v.leaf_count; ++l) {
      const bool precise = v.watertight && high_begin(v, l) != kInvalidId;
      for (uint32_t q = v.leaf_begin[l]; q < v.leaf_begin[l + 1]; ++q) {
        bool in_range = true;
        for (int k = 0; k < 4; ++k)
          for (int a = 0; a < 3; ++a) in_range = in_range && v.quads[q].v[k][a] != -32768;
        if (!in_range && !precise) {
          fail("quad " + str(q) + " has the coordinate -32768, outside [-32767, 32767]");
          return;
        }
        triangles += is_lone_primitive(v, l, q) ? 1 : 2;
      }
    }
    if (triangles != out.header.triangle_count)
      fail("the quads hold " + str(triangles) + " triangles, the header says " + str(out.header.triangle_count));
  }

  uint64_t high_quads_ = 0;

  // Clustered leaves (1.4), once the leaf ranges are known good: each header's fields in range
  // and decoding inside the lattice; the clusters' words in leaf order, each holding its index
  // stream, the section ending kClusterPadWords words after the last; every index naming a vertex inside its
  // cluster's words; and the triangles against the header's count. After this, no decode reads
  // outside ClusterData (cluster_window reads up to two words past a field's first).
  void check_clusters() {
    const SceneView& v = out.view;
    uint64_t triangles = 0;
    for (uint32_t l = 0; l < v.leaf_count; ++l) {
      const ClusterHeader& h = v.cluster_headers[l];
      const std::string where = "cluster " + str(l);
      const uint32_t shift = cluster_shift(h), index_width = cluster_index_width(h);
      if ((cluster_packed(h) >> 8) != 0 || shift > kMaxLatticeShift || index_width == 0 ||
          index_width > kMaxClusterIndexWidth)
        return fail(where + " has a lattice shift above " + str(kMaxLatticeShift) + ", an index width outside 1.." +
                    str(kMaxClusterIndexWidth) + " or a reserved bit set");
      uint64_t stride = 0;
      for (int a = 0; a < 3; ++a) {
        const uint64_t base = cluster_base(h, a), width = cluster_width(h, a);
        if (width > kMaxClusterWidth || base % (uint64_t(1) << shift) != 0)
          return fail(where + " has a base off its step or a vertex field wider than " + str(kMaxClusterWidth) + " bits");
        stride += width;
      }
      const uint32_t quads = v.leaf_begin[l + 1] - v.leaf_begin[l];
      const uint64_t begin = h.data_begin;
      const uint64_t last = cluster_words_ - kClusterPadWords;  // one past the last cluster's words
      const uint64_t end = l + 1 < v.leaf_count ? uint64_t(v.cluster_headers[l + 1].data_begin) : last;
      const uint64_t vertex_begin = begin + cluster_index_words(quads, index_width);
      if (begin != next_cluster_word_ || end < vertex_begin || end > last)
        return fail(where + ": its words at " + str(begin) + " are out of order, overlap the next cluster's or run past "
                    "ClusterData");
      next_cluster_word_ = end;
      // Vertices whose every bit lies before `end` (with no bits, any index reads the stream's
      // first word and the next, so there must be one).
      const uint64_t vertices = stride != 0 ? (end - vertex_begin) * 32 / stride : end > vertex_begin ? UINT64_MAX : 0;
      const ClusterDecode c = cluster_decode(h, v.cluster_data, quads);
      for (uint32_t j = 0; j < quads; ++j) {
        for (uint32_t k = 0; k < 4; ++k) {
          const uint32_t i = cluster_corner_index(c, j, k);
          if (i >= vertices)
            return fail(where + " quad " + str(j) + " names vertex " + str(i) + ", the cluster holds " + str(vertices));
          // The vertex's lattice point, in 64 bits: inside the lattice, so decode.h's 32-bit sum
          // is exact and float(n) too.
          uint32_t bit = i * c.stride;
          for (int a = 0; a < 3; ++a) {
            const uint64_t n = uint64_t(c.base[a]) + (uint64_t(cluster_field(c.vertices, bit, c.width[a])) << c.shift);
            if (n > uint64_t(kLatticeCells))
              return fail(where + " quad " + str(j) + " names a vertex outside the lattice");
            bit += c.width[a];
          }
        }
        triangles += is_lone_cluster_quad(c, j) ? 1 : 2;
      }
    }
    if (triangles != out.header.triangle_count)
      fail("the clusters hold " + str(triangles) + " triangles, the header says " + str(out.header.triangle_count));
  }

  uint64_t cluster_words_ = 0;
  uint64_t next_cluster_word_ = 0;

  // ClusterMaterials (format.h): each palette where the one before ends, of 2..(2 quads)
  // materials 1..31 bits wide, inside the section, every triangle's index inside its palette,
  // and the last palette at the end.
  void check_cluster_materials() {
    const SceneView& v = out.view;
    const uint32_t* m = v.cluster_materials;
    const uint64_t words = cluster_material_words_;
    uint64_t next = v.leaf_count;
    for (uint32_t l = 0; l < v.leaf_count; ++l) {
      if ((m[l] & kClusterPaletteFlag) == 0) continue;
      const std::string where = "cluster " + str(l) + "'s material palette";
      const uint64_t p = m[l] & ~kClusterPaletteFlag;
      const uint32_t quads = v.leaf_begin[l + 1] - v.leaf_begin[l];
      if (p != next || p >= words) return fail(where + " at word " + str(p) + " is out of order or past the section");
      const uint32_t count = cluster_palette_count(m[p]), entry_width = cluster_palette_entry_width(m[p]);
      if (entry_width == 0 || cluster_palette_reserved(m[p]) != 0)
        return fail(where + " has materials " + str(entry_width) + " bits wide (1 to 31) or reserved bits set");
      if (count < 2 || count > 2 * quads || p + cluster_palette_words(m[p], quads) > words)
        return fail(where + " has " + str(count) + " materials for " + str(quads) +
                    " quads (2 to one a triangle) or runs past the section");
      // Each stored index once: one a triangle (flag T), else one a quad (its first triangle's).
      const uint32_t step = cluster_palette_per_triangle(m[p]) ? 1 : 2;
      for (uint32_t t = 0; t < 2 * quads; t += step) {
        const uint32_t index = cluster_palette_index(m + p, t);
        if (index >= count)
          return fail(where + ": triangle " + str(t % 2) + " of quad " + str(t / 2) + " names entry " + str(index) +
                      " of " + str(count));
      }
      next = p + cluster_palette_words(m[p], quads);
    }
    if (next != words)
      fail("section ClusterMaterials holds " + str(words) + " words, its entries and palettes " + str(next));
  }
  uint64_t cluster_material_words_ = 0;

  // The scene frame (1.2): present exactly when kFeatureFrame is set, with a finite origin and
  // an exponent whose powers of two are normal doubles that keep a float ray in range.
  void check_frame() {
    const bool flagged = (out.header.feature_flags & kFeatureFrame) != 0;
    if (!flagged) {
      forbid(SectionType::SceneFrame, "frameless (kFeatureFrame clear)");
      return;
    }
    const SceneFrame* f = require<SceneFrame>(SectionType::SceneFrame, 1);
    if (!f) return;
    bool finite = f->reserved == 0;
    for (int a = 0; a < 3; ++a) finite = finite && std::isfinite(f->origin[a]);
    if (!finite || f->exponent < -kMaxFrameExponent || f->exponent > kMaxFrameExponent) {
      fail("scene frame has a non-finite origin, a nonzero reserved field or an exponent outside +-" +
           str(kMaxFrameExponent));
      return;
    }
    SceneView& v = out.view;
    v.framed = true;
    for (int a = 0; a < 3; ++a) v.frame_origin[a] = f->origin[a];
    v.frame_to_local = std::ldexp(1.0, -f->exponent);
    v.frame_to_world = std::ldexp(1.0, f->exponent);
  }

  void check_float() {
    const FileHeader& h = out.header;
    SceneView& v = out.view;
    v.quantized = false;
    forbid(SectionType::NodePairsQ16, "float");
    forbid(SectionType::WideNodesQ8, "float");
    if (h.feature_flags & kFeatureWideNodes) fail("the wide-nodes feature needs the watertight one");
    forbid(SectionType::LeafDecodeQ16, "float");
    forbid(SectionType::QuadsQ16, "float");
    forbid(SectionType::VertexLattice, "float");
    forbid(SectionType::LeafDecodeLattice, "float");
    forbid(SectionType::LeafWideBegin, "float");
    forbid(SectionType::QuadsHigh16, "float");
    forbid(SectionType::ClusterHeaders, "float");
    forbid(SectionType::ClusterData, "float");
    if (h.feature_flags & kFeatureClusters) fail("the clusters feature needs the wide-nodes one");
    if (h.feature_flags & kFeatureWatertight) fail("the watertight feature needs the quantized one");
    v.pairs_f32 = require<NodePairF32>(SectionType::NodePairsF32, h.node_pair_count);
    v.triangles = require<TriangleF32>(SectionType::TrianglesF32, h.primitive_count);
    if (!v.pairs_f32 || !v.triangles) return;
    if (h.triangle_count != h.primitive_count)
      fail("float file: triangle_count " + str(h.triangle_count) + " differs from primitive_count " +
           str(h.primitive_count));
    for (uint64_t t = 0; t < h.primitive_count; ++t) {
      bool finite = true;
      for (int k = 0; k < 3; ++k)
        for (int a = 0; a < 3; ++a) finite = finite && std::isfinite(v.triangles[t].v[k][a]);
      if (!finite) {
        fail("triangle " + str(t) + " has a non-finite coordinate");
        break;
      }
    }
    check_float_boxes(v.pairs_f32);
  }

  // Every box of a float tree but the empty child's is finite and not inverted.
  void check_float_boxes(const NodePairF32* pairs) {
    for (uint32_t i = 0; i < out.header.node_pair_count; ++i)
      for (int c = 0; c < 2; ++c) {
        if (pairs[i].info[c] == kEmptyNode) continue;
        const BoxF32& b = pairs[i].box[c];
        bool ok = true;
        for (int a = 0; a < 3; ++a) ok = ok && std::isfinite(b.lo[a]) && std::isfinite(b.hi[a]) && b.lo[a] <= b.hi[a];
        if (!ok) {
          fail("node pair " + str(i) + " child " + str(c) + " has a non-finite or inverted box");
          return;
        }
      }
  }

  bool allow_instances = true;  // false for an instanced scene's objects: two levels at most

  // An instanced scene (1.5): its tree over the instances, the instances, and each object, a
  // whole one-level file inside ObjectFiles, checked as a file of its own.
  void check_instanced() {
    const FileHeader& h = out.header;
    SceneView& v = out.view;
    if (!allow_instances) {
      fail("an instanced scene cannot be an object of another (two levels at most)");
      return;
    }
    if (h.feature_flags & kRequiredFeatureMask & ~uint32_t{kFeatureInstances})
      fail("the instances feature stands alone: no other required feature may join it");
    for (uint32_t type = uint32_t(SectionType::NodePairsQ16); type <= kLastKnownSection; ++type) {
      const SectionType t = SectionType(type);
      if (t != SectionType::NodePairsF32 && t != SectionType::ObjectTable && t != SectionType::ObjectFiles &&
          t != SectionType::Instances && t != SectionType::Metadata)
        forbid(t, "instanced (its geometry is in its objects)");
    }
    if (h.primitive_count != h.leaf_count)
      fail("instanced scene: primitive_count " + str(h.primitive_count) + " differs from leaf_count " +
           str(h.leaf_count) + " (both count the instances)");
    if (h.max_leaf_primitives != 1) fail("instanced scene: max_leaf_primitives is not 1 (a leaf is one instance)");
    if (h.box_grid_step != 0.0f || h.box_grid_origin[0] != 0.0f || h.box_grid_origin[1] != 0.0f ||
        h.box_grid_origin[2] != 0.0f)
      fail("instanced scene: the box grid is not zero");
    v.instanced = true;
    v.pairs_f32 = require<NodePairF32>(SectionType::NodePairsF32, h.node_pair_count);
    out.instances = require<InstanceRecord>(SectionType::Instances, h.leaf_count);
    const SectionEntry* table = find(SectionType::ObjectTable);
    const SectionEntry* files = find(SectionType::ObjectFiles);
    if (!table) fail("missing required section ObjectTable");
    if (!files) fail("missing required section ObjectFiles");
    if (table && (table->size == 0 || table->size % sizeof(ObjectEntry) != 0 ||
                  table->size / sizeof(ObjectEntry) > kMaxObjects))
      fail("section ObjectTable holds " + str(table->size) + " bytes, not 1.." + str(kMaxObjects) + " x " +
           str(sizeof(ObjectEntry)));
    if (const SectionEntry* m = find(SectionType::Metadata)) {
      out.metadata = data + m->offset;
      out.metadata_size = m->size;
    }
    if (!out.problems.empty()) return;
    check_float_boxes(v.pairs_f32);
    check_tree(v.pairs_f32);
    const uint64_t object_count = table->size / sizeof(ObjectEntry);
    for (uint32_t i = 0; i < h.leaf_count; ++i) {
      const InstanceRecord& inst = out.instances[i];
      bool finite = true;
      for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 4; ++c) finite = finite && std::isfinite(inst.to_world[r][c]) && std::isfinite(inst.to_object[r][c]);
      if (inst.object >= object_count) {
        fail("instance " + str(i) + " names object " + str(inst.object) + " of " + str(object_count));
        return;
      }
      if (!finite) {
        fail("instance " + str(i) + " has a non-finite transform");
        return;
      }
    }
    if (!out.problems.empty()) return;
    check_objects(reinterpret_cast<const ObjectEntry*>(data + table->offset), object_count, *files);
    if (!out.problems.empty()) return;
    uint64_t triangles = 0;  // no overflow: at most 2^31 instances of objects of at most 2^33 triangles
    for (uint32_t i = 0; i < h.leaf_count; ++i) triangles += out.objects[out.instances[i].object].header.triangle_count;
    if (triangles != h.triangle_count)
      fail("instanced scene: triangle_count " + str(h.triangle_count) + ", its instances draw " + str(triangles));
  }

  // The objects, in ObjectTable's order: inside ObjectFiles, each after the one before, each a
  // valid one-level file. ObjectFiles' checksum, when verified, covered their bytes already.
  void check_objects(const ObjectEntry* table, uint64_t count, const SectionEntry& files) {
    uint64_t previous_end = files.offset;
    const uint64_t files_end = files.offset + files.size;
    out.objects.reserve(size_t(count));
    for (uint64_t k = 0; k < count; ++k) {
      ObjectEntry e;
      std::memcpy(&e, &table[k], sizeof e);
      const std::string name = "object " + str(k);
      if (e.offset % kSectionAlignment != 0 || e.offset < previous_end || e.offset > files_end ||
          e.size > files_end - e.offset) {
        fail(name + " [" + str(e.offset) + ", +" + str(e.size) +
             ") is not a 64-byte aligned range of ObjectFiles after the object before it");
        return;
      }
      previous_end = e.offset + e.size;
      FileCheck object;
      Checker checker{data + e.offset, e.size, object};
      checker.options_verify = false;
      checker.allow_instances = false;
      checker.run();
      if (!object.ok()) {
        fail(name + ": " + object.problems.front() +
             (object.problems.size() > 1 ? " (and " + str(object.problems.size() - 1) + " more problems)" : ""));
        return;
      }
      out.objects.push_back(std::move(object));
    }
  }

  void run() {
    if (reinterpret_cast<uintptr_t>(data) % 8 != 0) {
      fail("file image is not 8-byte aligned in memory");
      return;
    }
    if (!read_header()) return;
    read_sections();
    check_counts();
    if (!out.problems.empty()) return;  // counts are not trustworthy enough to go on
    const FileHeader& h = out.header;
    SceneView& v = out.view;
    v.node_pair_count = h.node_pair_count;
    v.leaf_count = h.leaf_count;
    v.primitive_count = h.primitive_count;
    for (int a = 0; a < 3; ++a) v.grid_origin[a] = h.box_grid_origin[a];
    v.grid_step = h.box_grid_step;
    if (h.feature_flags & kFeatureInstances) {
      check_instanced();
      return;
    }
    forbid(SectionType::ObjectTable, "one-level (kFeatureInstances clear)");
    forbid(SectionType::ObjectFiles, "one-level (kFeatureInstances clear)");
    forbid(SectionType::Instances, "one-level (kFeatureInstances clear)");
    v.leaf_begin = require<uint32_t>(SectionType::LeafPrimitiveBegin, uint64_t(h.leaf_count) + 1);
    if (h.feature_flags & kFeatureQuantized)
      check_quantized();
    else
      check_float();
    check_frame();
    if (h.feature_flags & kFeatureClusters) {
      forbid(SectionType::MaterialIds, "clustered (its materials are in ClusterMaterials)");
      if (const SectionEntry* m = find(SectionType::ClusterMaterials)) {
        if (m->size % 4 != 0 || m->size / 4 < h.leaf_count || m->size / 4 > uint64_t(kClusterPaletteFlag))
          fail("section ClusterMaterials holds " + str(m->size) + " bytes, not a whole number of words from " +
               str(h.leaf_count) + " (one a cluster) to 2^31");
        else
          v.cluster_materials = reinterpret_cast<const uint32_t*>(data + m->offset);
        cluster_material_words_ = m->size / 4;
      }
    } else {
      forbid(SectionType::ClusterMaterials, "quad-leaf (kFeatureClusters clear)");
      if (find(SectionType::MaterialIds))
        out.material_ids = v.material_ids = require<uint32_t>(SectionType::MaterialIds, h.primitive_count);
    }
    if (find(SectionType::SourceTriangleIds)) {
      const uint64_t ids = (h.feature_flags & kFeatureQuantized) ? 2 * h.primitive_count : h.primitive_count;
      out.source_triangle_ids = require<uint32_t>(SectionType::SourceTriangleIds, ids);
    }
    if (const SectionEntry* m = find(SectionType::Metadata)) {
      out.metadata = data + m->offset;
      out.metadata_size = m->size;
    }
    if (!out.problems.empty()) return;
    check_leaf_ranges(v.leaf_begin);
    if (!out.problems.empty()) return;
    if (v.leaf_high_begin) check_precise_leaves();
    if (v.cluster_headers && out.problems.empty()) {
      check_clusters();
      if (v.cluster_materials) check_cluster_materials();
    }
    else if (v.quantized && out.problems.empty())
      check_quads();
    if (v.wide_nodes)
      check_wide_tree(v.wide_nodes, v.leaf_begin);
    else if (v.quantized)
      check_tree(v.pairs_q16);
    else
      check_tree(v.pairs_f32);
  }
};

}  // namespace

uint32_t header_checksum(const FileHeader& header, const SectionEntry* table, uint32_t count) {
  FileHeader h = header;
  h.header_crc = 0;
  const uint32_t crc = crc32(&h, sizeof h);
  return crc32(table, size_t(count) * sizeof(SectionEntry), crc);
}

const char* section_type_name(uint32_t type) {
  switch (SectionType(type)) {
    case SectionType::NodePairsQ16: return "NodePairsQ16";
    case SectionType::WideNodesQ8: return "WideNodesQ8";
    case SectionType::NodePairsF32: return "NodePairsF32";
    case SectionType::LeafDecodeQ16: return "LeafDecodeQ16";
    case SectionType::LeafPrimitiveBegin: return "LeafPrimitiveBegin";
    case SectionType::QuadsQ16: return "QuadsQ16";
    case SectionType::TrianglesF32: return "TrianglesF32";
    case SectionType::MaterialIds: return "MaterialIds";
    case SectionType::Metadata: return "Metadata";
    case SectionType::VertexLattice: return "VertexLattice";
    case SectionType::LeafDecodeLattice: return "LeafDecodeLattice";
    case SectionType::SourceTriangleIds: return "SourceTriangleIds";
    case SectionType::LeafWideBegin: return "LeafWideBegin";
    case SectionType::QuadsHigh16: return "QuadsHigh16";
    case SectionType::SceneFrame: return "SceneFrame";
    case SectionType::ClusterHeaders: return "ClusterHeaders";
    case SectionType::ClusterData: return "ClusterData";
    case SectionType::ClusterMaterials: return "ClusterMaterials";
    case SectionType::ObjectTable: return "ObjectTable";
    case SectionType::ObjectFiles: return "ObjectFiles";
    case SectionType::Instances: return "Instances";
  }
  return "unknown";
}

const char* section_purpose(uint32_t type) {
  switch (SectionType(type)) {
    case SectionType::NodePairsQ16: return "BVH node boxes, 16-bit on the global grid";
    case SectionType::WideNodesQ8: return "8-wide BVH nodes, 8-bit child boxes in each node's frame";
    case SectionType::NodePairsF32: return "BVH node boxes, float";
    case SectionType::LeafDecodeQ16: return "per-leaf cube to decode the quads (paper mode)";
    case SectionType::LeafPrimitiveBegin: return "which primitives each leaf holds";
    case SectionType::QuadsQ16: return "the geometry: quads of 16-bit vertices";
    case SectionType::TrianglesF32: return "the geometry: float triangles";
    case SectionType::MaterialIds: return "material per primitive: the scene has several";
    case SectionType::Metadata: return "provenance: generator, mode, options, source name";
    case SectionType::VertexLattice: return "the global vertex lattice (watertight mode)";
    case SectionType::LeafDecodeLattice: return "per-leaf lattice base and step (watertight mode)";
    case SectionType::SourceTriangleIds: return "hit id to source triangle, asked for with --keep-ids";
    case SectionType::LeafWideBegin: return "which leaves keep 32-bit offsets to meet the error budget";
    case SectionType::QuadsHigh16: return "high halves of those leaves' 32-bit offsets";
    case SectionType::SceneFrame: return "local frame: the scene is far from the origin, or very large or small";
    case SectionType::ClusterHeaders: return "per-cluster lattice base, step and bit widths (clustered leaves)";
    case SectionType::ClusterData: return "the geometry: clusters' quad indices and bit-packed vertices";
    case SectionType::ClusterMaterials: return "material per cluster, or a small palette: the scene has several";
    case SectionType::ObjectTable: return "where each object's file is (instanced scene)";
    case SectionType::ObjectFiles: return "the objects: whole one-level files (instanced scene)";
    case SectionType::Instances: return "each instance's object, transform and user id";
  }
  return "unknown to this reader: skipped";
}

FileCheck check_file(const uint8_t* data, uint64_t size, const CheckOptions& options) {
  FileCheck out;
  Checker checker{data, size, out};
  checker.options_verify = options.verify_checksums;
  checker.run();
  if (!out.ok()) {
    out.view = SceneView{};
    out.instances = nullptr;
    out.objects.clear();
  }
  return out;
}

InstancedView instanced_view(const FileCheck& check, const SceneView* object_views) {
  InstancedView v;
  v.node_pair_count = check.header.node_pair_count;
  v.instance_count = check.header.leaf_count;
  v.object_count = uint32_t(check.objects.size());
  v.pairs = check.view.pairs_f32;
  v.instances = check.instances;
  v.objects = object_views;
  return v;
}

std::string check_failure_message(const std::string& name, const FileCheck& check) {
  std::string message = name + ": " + (check.problems.empty() ? "no problem" : check.problems.front());
  if (check.problems.size() > 1)
    message += " (and " + std::to_string(check.problems.size() - 1) + " more problems)";
  return message;
}

}  // namespace qbvh16
