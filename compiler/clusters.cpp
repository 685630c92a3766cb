// clusters.cpp - each leaf's corners gathered into its distinct lattice points (first seen,
// first stored), then written as bit fields: two passes over the leaves, the first sizing each
// cluster (so the second can place it), both parallel over leaves.
#include "clusters.h"

#include <algorithm>
#include <array>
#include <stdexcept>
#include <string>

#include "parallel.h"
#include "qbvh16/detail/decode.h"
#include "writer.h"

namespace qbvh16::compiler {
namespace {

using Point = std::array<int32_t, 3>;

// Corner k of quad q in leaf l as a lattice point: n = base + offset * 2^shift, the offset 16
// bits or, in a precise leaf, 32 (decode.h decodes the same n).
Point lattice_point(const EncodedScene& s, uint32_t l, uint32_t q, int k) {
  const LeafDecodeLattice& d = s.leaf_lattice[l];
  const bool precise = !s.leaf_high_begin.empty() && s.leaf_high_begin[l] != kInvalidId;
  Point n;
  for (int a = 0; a < 3; ++a) {
    int64_t offset = s.quads[q].v[k][a];
    if (precise) {
      const QuadQ16& high = s.quads_high[s.leaf_high_begin[l] + (q - s.leaf_begin[l])];
      offset = int32_t(uint32_t(uint16_t(high.v[k][a])) << 16 | uint16_t(s.quads[q].v[k][a]));
    }
    n[a] = int32_t(int64_t(d.base[a]) + offset * (int64_t(1) << d.shift));
  }
  return n;
}

// One leaf as a cluster: its distinct points in first-seen order, each corner's index into
// them, and the header's fields.
struct Cluster {
  std::vector<Point> points;
  std::vector<uint16_t> corner;  // 4 per quad
  uint32_t base[3] = {0, 0, 0};
  uint32_t width[3] = {0, 0, 0};
  uint32_t shift = 0;
  uint32_t index_width = 1;

  uint64_t index_words() const { return cluster_index_words(corner.size() / 4, index_width); }
  uint64_t vertex_words() const { return (uint64_t(points.size()) * (width[0] + width[1] + width[2]) + 31) / 32; }
};

// Distinct points found through a small open-addressing table (a leaf has at most
// 4 * kMaxWideGroupPrimitives = 512 corners), so the order is the corners' order.
class PointTable {
 public:
  uint16_t insert(const Point& p, std::vector<Point>& points) {
    uint64_t h = uint64_t(uint32_t(p[0])) * 0x9E3779B97F4A7C15ull ^ uint64_t(uint32_t(p[1])) * 0xC2B2AE3D27D4EB4Full ^
                 uint64_t(uint32_t(p[2])) * 0x165667B19E3779F9ull;
    for (uint32_t i = uint32_t(h >> 54);; i = (i + 1) & (kSize - 1)) {
      if (slot_[i] == kEmpty) {
        slot_[i] = uint16_t(points.size());
        points.push_back(p);
        return slot_[i];
      }
      if (points[slot_[i]] == p) return slot_[i];
    }
  }
  void clear() { slot_.fill(kEmpty); }

 private:
  static constexpr uint32_t kSize = 1024;  // twice the most corners, a power of two
  static constexpr uint16_t kEmpty = 0xFFFF;
  std::array<uint16_t, kSize> slot_;
};
static_assert(4 * kMaxWideGroupPrimitives * 2 <= 1024, "PointTable holds a leaf's corners at half load");

void gather(const EncodedScene& s, uint32_t l, PointTable& table, Cluster& c) {
  c.points.clear();
  c.corner.clear();
  table.clear();
  for (uint32_t q = s.leaf_begin[l]; q < s.leaf_begin[l + 1]; ++q)
    for (int k = 0; k < 4; ++k) c.corner.push_back(table.insert(lattice_point(s, l, q, k), c.points));
  c.shift = s.leaf_lattice[l].shift;
  for (int a = 0; a < 3; ++a) {
    int32_t lo = c.points[0][a], hi = lo;
    for (const Point& p : c.points) {
      lo = std::min(lo, p[a]);
      hi = std::max(hi, p[a]);
    }
    // Every point is a multiple of the leaf's step (its base is), so the lowest is a base.
    if (lo < 0 || hi > kLatticeCells || lo >= int32_t(1) << kClusterBaseBits)
      throw WriteError("leaf " + std::to_string(l) + " has a vertex outside the lattice");
    c.base[a] = uint32_t(lo);
    c.width[a] = bit_length(uint32_t(hi - lo) >> c.shift);
  }
  c.index_width = cluster_index_width_for(uint32_t(c.points.size()));
  if (c.index_width > kMaxClusterIndexWidth)
    throw WriteError("leaf " + std::to_string(l) + " has " + std::to_string(c.points.size()) +
                     " distinct vertices, more than a cluster's indices reach");
}

// ORs `value` (< 2^width, width <= 32) into the zeroed stream at bit `bit`, touching the next
// word only when the field straddles into it (so a stream's last field stays inside it).
void put_bits(uint32_t* words, uint64_t bit, uint32_t value) {
  const uint64_t shifted = uint64_t(value) << (bit & 31);
  words[bit >> 5] |= uint32_t(shifted);
  if (shifted >> 32) words[(bit >> 5) + 1] |= uint32_t(shifted >> 32);
}

// ClusterMaterials (format.h): a cluster of one material stores it in its entry; one of
// several, a palette of its distinct materials in first-seen order and a small index a
// triangle (two a quad: its quad may join two materials; a lone triangle's second repeats its
// first). `materials`: 2 a primitive (EncodedScene::triangle_materials).
std::vector<uint32_t> encode_materials(const EncodedScene& s, const std::vector<uint32_t>& materials, uint64_t& palettes) {
  const uint32_t leaves = uint32_t(s.leaf_count());
  std::vector<uint32_t> out(leaves, 0);
  std::vector<uint32_t> palette;
  palettes = 0;
  for (uint32_t l = 0; l < leaves; ++l) {
    const uint32_t first = s.leaf_begin[l], quads = s.leaf_begin[l + 1] - first;
    const uint32_t* material = materials.data() + 2 * uint64_t(first);
    palette.clear();
    for (uint32_t t = 0; t < 2 * quads; ++t) {
      const uint32_t m = material[t];
      if (m >= kClusterPaletteFlag)
        throw WriteError("format limit exceeded: material " + std::to_string(m) + ", at most " +
                         std::to_string(kClusterPaletteFlag - 1));
      if (std::find(palette.begin(), palette.end(), m) == palette.end()) palette.push_back(m);
    }
    if (palette.size() == 1) {
      out[l] = palette[0];
      continue;
    }
    ++palettes;
    const uint32_t count = uint32_t(palette.size());
    // The fewest bits of the largest material (at least 1: of two distinct materials one is).
    const uint32_t entry_width = bit_length(*std::max_element(palette.begin(), palette.end()));
    const uint32_t index_width = cluster_palette_index_width(count);
    // An index a triangle only where some quad joins two materials; else one a quad.
    bool per_triangle = false;
    for (uint32_t j = 0; j < quads; ++j) per_triangle |= material[2 * j] != material[2 * j + 1];
    const uint64_t p = out.size();
    const uint64_t words = cluster_palette_words(count, entry_width, quads, per_triangle);
    if (p + words > kClusterPaletteFlag)
      throw WriteError("format limit exceeded: more than 2^31 words of cluster materials");
    out[l] = kClusterPaletteFlag | uint32_t(p);
    out.resize(p + words, 0);
    out[p] = make_cluster_palette_word(count, entry_width, per_triangle);
    uint32_t* entries = out.data() + p + 1;
    for (uint32_t i = 0; i < count; ++i) put_bits(entries, uint64_t(i) * entry_width, palette[i]);
    uint32_t* indices = entries + cluster_palette_entry_words(count, entry_width);
    const uint32_t step = per_triangle ? 1 : 2;  // the triangles that name an index
    for (uint32_t t = 0; t < 2 * quads; t += step) {
      const uint32_t index = uint32_t(std::find(palette.begin(), palette.end(), material[t]) - palette.begin());
      put_bits(indices, uint64_t(t / step) * index_width, index);
    }
  }
  return out;
}

}  // namespace

void encode_clusters(EncodedScene& s, unsigned threads, ClusterReport* report) {
  if (!s.wide() || s.mode != Mode::Watertight || s.clustered())
    throw std::logic_error("encode_clusters: needs a watertight scene of quads with wide nodes");
  const uint32_t leaves = uint32_t(s.leaf_count());
  // Pass 1: each cluster's size in words, then their places.
  std::vector<uint64_t> words(uint64_t(leaves) + 1, 0);
  std::vector<ClusterReport> parts(leaves);
  parallel_ranges(leaves, threads, [&](uint64_t begin, uint64_t end) {
    PointTable table;
    Cluster c;
    for (uint64_t l = begin; l < end; ++l) {
      gather(s, uint32_t(l), table, c);
      words[l + 1] = c.index_words() + c.vertex_words();
      parts[l] = ClusterReport{c.points.size(), c.points.size() * (c.width[0] + c.width[1] + c.width[2]),
                               uint64_t(c.corner.size()) * c.index_width};
    }
  });
  for (uint32_t l = 0; l < leaves; ++l) words[l + 1] += words[l];
  if (words[leaves] + kClusterPadWords > uint64_t(UINT32_MAX))
    throw WriteError("format limit exceeded: " + std::to_string(words[leaves]) + " words of cluster data, at most " +
                     std::to_string(UINT32_MAX - kClusterPadWords));
  // Pass 2: the headers and the streams, each cluster into its own words (the padding after
  // the last stays 0).
  s.cluster_headers.resize(leaves);
  s.cluster_data.assign(words[leaves] + kClusterPadWords, 0);
  parallel_ranges(leaves, threads, [&](uint64_t begin, uint64_t end) {
    PointTable table;
    Cluster c;
    for (uint64_t l = begin; l < end; ++l) {
      gather(s, uint32_t(l), table, c);
      s.cluster_headers[l] = make_cluster_header(c.base, c.width, c.shift, c.index_width, uint32_t(words[l]));
      uint32_t* indices = s.cluster_data.data() + words[l];
      for (size_t i = 0; i < c.corner.size(); ++i) put_bits(indices, i * c.index_width, c.corner[i]);
      uint32_t* vertices = indices + c.index_words();
      uint64_t bit = 0;
      for (const Point& p : c.points)
        for (int a = 0; a < 3; ++a) {
          put_bits(vertices, bit, uint32_t(p[a] - int32_t(c.base[a])) >> c.shift);
          bit += c.width[a];
        }
    }
  });
  uint64_t palettes = 0;
  if (!s.material_ids.empty()) throw std::logic_error("encode_clusters: materials per primitive, not per triangle");
  if (!s.triangle_materials.empty()) {
    s.cluster_materials = encode_materials(s, s.triangle_materials, palettes);
    std::vector<uint32_t>().swap(s.triangle_materials);
  }
  if (report) {
    *report = ClusterReport{};
    report->palettes = palettes;
    for (const ClusterReport& p : parts) {
      report->vertices += p.vertices;
      report->vertex_bits += p.vertex_bits;
      report->index_bits += p.index_bits;
    }
  }
  std::vector<QuadQ16>().swap(s.quads);
  std::vector<QuadQ16>().swap(s.quads_high);
  std::vector<uint32_t>().swap(s.leaf_high_begin);
  std::vector<LeafDecodeLattice>().swap(s.leaf_lattice);
}

}  // namespace qbvh16::compiler
