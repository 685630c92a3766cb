// quantize.cpp - leaf encoding, bottom-up decoded boxes, outward box rounding, pair layout.
#include "quantize.h"

#include <array>
#include <atomic>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <utility>

#include "lattice.h"
#include "parallel.h"
#include "qbvh16/detail/decode.h"

namespace qbvh16::compiler {
namespace {

double distance(const double a[3], const float b[3]) {
  const double dx = a[0] - b[0], dy = a[1] - b[1], dz = a[2] - b[2];
  return std::sqrt(dx * dx + dy * dy + dz * dz);
}

float round_up_to_float(double x) {
  float f = float(x);
  if (double(f) < x) f = std::nextafter(f, std::numeric_limits<float>::infinity());
  return f;
}

// The leaf's cube: centre of its bounding box, scale such that every vertex is within
// 32767 steps of the centre on every axis.
LeafDecodeQ16 leaf_cube(const SourceMesh& mesh, const std::vector<SourcePrimitive>& prims,
                        const uint32_t* order, uint32_t count) {
  double lo[3] = {INFINITY, INFINITY, INFINITY}, hi[3] = {-INFINITY, -INFINITY, -INFINITY};
  for (uint32_t i = 0; i < count; ++i)
    for (uint32_t v : prims[order[i]].vertex)
      for (int a = 0; a < 3; ++a) {
        lo[a] = std::min(lo[a], mesh.positions[v][a]);
        hi[a] = std::max(hi[a], mesh.positions[v][a]);
      }
  LeafDecodeQ16 d{};
  double reach = 0;
  for (int a = 0; a < 3; ++a) {
    d.centre[a] = float(0.5 * lo[a] + 0.5 * hi[a]);
    reach = std::max({reach, d.centre[a] - lo[a], hi[a] - d.centre[a]});
  }
  // A leaf whose vertices all coincide needs no resolution, but the scale must stay positive.
  d.scale = reach > 0 ? round_up_to_float(reach / kQuantizedVertexMax)
                      : std::numeric_limits<float>::min();
  return d;
}

// The 16-bit value whose decode is nearest to x (ties to the smaller q).
int16_t quantize_vertex(const LeafDecodeQ16& d, int axis, double x) {
  const double guess = std::nearbyint((x - d.centre[axis]) / d.scale);
  const double limit = kQuantizedVertexMax;
  const long base = long(std::max(-limit, std::min(limit, guess)));
  long best = base;
  double best_error = INFINITY;
  for (long q = base - 1; q <= base + 1; ++q) {
    if (q < -long(kQuantizedVertexMax) || q > long(kQuantizedVertexMax)) continue;
    const double e = std::fabs(double(decode_vertex_coordinate(d.centre[axis], d.scale, int16_t(q))) - x);
    if (e < best_error) {
      best_error = e;
      best = q;
    }
  }
  return int16_t(best);
}

float box_grid_step(const Aabb& root, const float origin[3]) {
  double extent = 0;
  for (int a = 0; a < 3; ++a) extent = std::max(extent, double(root.hi[a]) - origin[a]);
  float step = std::max(round_up_to_float(extent / kQuantizedBoxMax), std::numeric_limits<float>::min());
  for (;;) {
    bool covers = true;
    for (int a = 0; a < 3; ++a)
      covers = covers && decode_box_coordinate(origin[a], step, kQuantizedBoxMax) >= root.hi[a];
    if (covers) return step;
    step = std::nextafter(step, std::numeric_limits<float>::infinity());
  }
}

}  // namespace

uint16_t quantize_box_lo(float origin, float step, float x) {
  double q = std::floor((double(x) - origin) / step);
  q = std::max(0.0, std::min(double(kQuantizedBoxMax), q));
  uint32_t k = uint32_t(q);
  while (k > 0 && decode_box_coordinate(origin, step, uint16_t(k)) > x) --k;
  while (k < kQuantizedBoxMax && decode_box_coordinate(origin, step, uint16_t(k + 1)) <= x) ++k;
  // Where the step is below the float spacing of the coordinates, several q decode to the same
  // value; take the smallest of them, as quantize_box_hi does, so that lo <= hi also holds for
  // the integers of a box that is flat on this axis.
  while (k > 0 && decode_box_coordinate(origin, step, uint16_t(k - 1)) == decode_box_coordinate(origin, step, uint16_t(k)))
    --k;
  if (decode_box_coordinate(origin, step, uint16_t(k)) > x)
    throw std::logic_error("box grid does not cover a box (lo)");
  return uint16_t(k);
}

uint16_t quantize_box_hi(float origin, float step, float x) {
  double q = std::ceil((double(x) - origin) / step);
  q = std::max(0.0, std::min(double(kQuantizedBoxMax), q));
  uint32_t k = uint32_t(q);
  while (k < kQuantizedBoxMax && decode_box_coordinate(origin, step, uint16_t(k)) < x) ++k;
  while (k > 0 && decode_box_coordinate(origin, step, uint16_t(k - 1)) >= x) --k;
  if (decode_box_coordinate(origin, step, uint16_t(k)) < x)
    throw std::logic_error("box grid does not cover a box (hi)");
  return uint16_t(k);
}

namespace {

// What the stages below share: the inputs, the leaf order, the decoded boxes, and the scene
// being filled. One struct, so that each stage is a function of what it reads and writes.
struct Quantizer {
  const SourceMesh& mesh;
  const std::vector<SourcePrimitive>& prims;
  const Bvh& bvh;
  const QuantizeOptions& options;
  QuantizeReport* report;
  const bool quantized;   // Q16 boxes and quads: paper and watertight modes
  const bool watertight;  // vertices on the global lattice (a subset of quantized)

  std::vector<uint32_t> leaf_nodes;    // BVH node of each leaf, in file order
  std::vector<uint32_t> leaf_of_node;  // leaf index of each leaf node
  LatticePlan lattice;                 // watertight mode
  std::vector<Aabb> leaf_box;          // per leaf: box of what its primitives decode to
  std::vector<double> leaf_error;      // per leaf: largest source-to-decoded vertex distance
  std::vector<Aabb> box;               // per BVH node: box of its decoded geometry
  std::vector<uint32_t> pair_of;       // per inner node: the pair holding its two children
  uint32_t pair_count = 0;
  EncodedScene out;

  Quantizer(const SourceMesh& m, const QuadPairing& pairing, const Bvh& b, const QuantizeOptions& o,
            QuantizeReport* r)
      : mesh(m), prims(pairing.primitives), bvh(b), options(o), report(r),
        quantized(is_quantized(o.mode)), watertight(o.mode == Mode::Watertight) {
    out.mode = o.mode;
  }

  uint64_t leaf_count() const { return leaf_nodes.size(); }
  // The stage's progress bar at `share` of its passes (their times measured at 13.3M).
  void reached(double share) const {
    if (options.progress) options.progress->reach(share);
  }
  const BuildNode& leaf_node(uint64_t l) const { return bvh.nodes[leaf_nodes[l]]; }

  // Leaves in depth-first order, which is the node order; primitives follow their leaves, so
  // a leaf's primitives are one range of every per-primitive section.
  void order_leaves() {
    leaf_of_node.assign(bvh.nodes.size(), 0);
    for (uint32_t n = 0; n < bvh.nodes.size(); ++n)
      if (bvh.nodes[n].leaf()) {
        leaf_of_node[n] = uint32_t(leaf_nodes.size());
        leaf_nodes.push_back(n);
      }
    out.leaf_begin.resize(leaf_count() + 1);
    uint32_t first = 0;
    for (uint64_t l = 0; l < leaf_count(); ++l) {
      out.leaf_begin[l] = first;
      first += leaf_node(l).count;
      out.max_leaf_primitives = std::max(out.max_leaf_primitives, leaf_node(l).count);
    }
    out.leaf_begin[leaf_count()] = first;
  }

  // Sizes every per-leaf and per-primitive section up front, so that the leaves can then be
  // encoded in parallel, each writing only its own ranges. Watertight mode plans its lattice
  // here: each leaf's base and shift, and which leaves keep 32-bit offsets for the error budget.
  void allocate_sections() {
    if (watertight) {
      lattice = plan_lattice(mesh, prims, bvh, leaf_nodes, options.max_lattice_shift, options.threads,
                             options.min_lattice_shift);
      out.lattice = lattice.lattice;
      out.leaf_lattice = lattice.leaves;
      out.quads.resize(prims.size());
      // Precise leaves' high halves, compact in leaf order.
      uint32_t precise_count = 0;
      for (uint64_t l = 0; l < leaf_count(); ++l)
        if (lattice.precise[l]) precise_count += leaf_node(l).count;
      if (precise_count) {
        out.leaf_high_begin.assign(leaf_count(), kInvalidId);
        out.quads_high.resize(precise_count);
        uint32_t next = 0;
        for (uint64_t l = 0; l < leaf_count(); ++l)
          if (lattice.precise[l]) {
            out.leaf_high_begin[l] = next;
            next += leaf_node(l).count;
          }
      }
      if (report) report->precise_leaves = std::count(lattice.precise.begin(), lattice.precise.end(), uint8_t(1));
    } else if (quantized) {
      out.leaf_decode.resize(leaf_count());
      out.quads.resize(prims.size());
    } else {
      out.triangles.resize(prims.size());
    }
  }

  // Watertight: offsets from the leaf's base on its step, split into low and high halves for a
  // precise leaf. Box and error are taken from the decoded vertex, as the runtimes will see it.
  void encode_lattice_leaf(uint64_t l, const uint32_t* order, uint32_t count, Aabb& box, double& error) {
    const LeafDecodeLattice& d = out.leaf_lattice[l];
    const bool precise = lattice.precise[l];
    for (uint32_t i = 0; i < count; ++i) {
      QuadQ16& quad = out.quads[out.leaf_begin[l] + i];
      QuadQ16* high = precise ? &out.quads_high[out.leaf_high_begin[l] + i] : nullptr;
      for (int k = 0; k < 4; ++k) {
        const uint32_t v = prims[order[i]].vertex[k];
        // Exact: the snapped point and the base are both multiples of the leaf's step.
        for (int a = 0; a < 3; ++a) {
          const int32_t offset = (lattice.point[v][a] - d.base[a]) / (int32_t(1) << d.shift);
          quad.v[k][a] = int16_t(uint16_t(uint32_t(offset) & 0xFFFFu));
          if (high) high->v[k][a] = int16_t(uint16_t(uint32_t(offset) >> 16));
        }
        float decoded[3];
        if (high)
          decode_precise_lattice_vertex(out.lattice, d, quad.v[k], high->v[k], decoded);
        else
          decode_lattice_vertex(out.lattice, d, quad.v[k], decoded);
        box.grow(decoded);
        error = std::max(error, distance(mesh.positions[v].data(), decoded));
      }
    }
  }

  // Paper: 16-bit vertices in the leaf's own cube (the paper's method).
  void encode_cube_leaf(uint64_t l, const uint32_t* order, uint32_t count, Aabb& box, double& error) {
    const LeafDecodeQ16 d = leaf_cube(mesh, prims, order, count);
    out.leaf_decode[l] = d;
    for (uint32_t i = 0; i < count; ++i) {
      QuadQ16& quad = out.quads[out.leaf_begin[l] + i];
      for (int k = 0; k < 4; ++k) {
        const auto& p = mesh.positions[prims[order[i]].vertex[k]];
        for (int a = 0; a < 3; ++a) quad.v[k][a] = quantize_vertex(d, a, p[a]);
        float decoded[3];
        decode_vertex(d, quad.v[k], decoded);
        box.grow(decoded);
        error = std::max(error, distance(p.data(), decoded));
      }
    }
  }

  // Float: the source triangles rounded to float.
  void encode_float_leaf(uint64_t l, const uint32_t* order, uint32_t count, Aabb& box, double& error) {
    for (uint32_t i = 0; i < count; ++i) {
      TriangleF32& tri = out.triangles[out.leaf_begin[l] + i];
      for (int k = 0; k < 3; ++k) {
        const auto& p = mesh.positions[prims[order[i]].vertex[k]];
        for (int a = 0; a < 3; ++a) tri.v[k][a] = float(p[a]);
        box.grow(tri.v[k]);
        error = std::max(error, distance(p.data(), tri.v[k]));
      }
    }
  }

  // Every leaf independently (hence in parallel, and the same bytes for any thread count),
  // keeping the box of what it decodes to: node boxes are built from these, not from the
  // source, so they bound exactly the geometry the runtimes intersect.
  void encode_leaves() {
    leaf_box.assign(leaf_count(), Aabb{});
    leaf_error.assign(leaf_count(), 0.0);
    parallel_for(leaf_count(), options.threads, [&](uint64_t l) {
      const BuildNode& node = leaf_node(l);
      const uint32_t* order = bvh.order.data() + node.first;
      Aabb leaf;
      double error = 0;
      if (watertight)
        encode_lattice_leaf(l, order, node.count, leaf, error);
      else if (quantized)
        encode_cube_leaf(l, order, node.count, leaf, error);
      else
        encode_float_leaf(l, order, node.count, leaf, error);
      leaf_box[l] = leaf;
      leaf_error[l] = error;
    });
    if (report) {
      report->max_vertex_error = 0;
      for (double e : leaf_error) report->max_vertex_error = std::max(report->max_vertex_error, e);
    }
  }

  // Per primitive (or, with triangle_materials, per triangle of each: 2 a primitive, a lone
  // triangle's second its first), in file order; only a scene with several materials stores them.
  void store_material_ids() {
    if (mesh.material_count <= 1) return;
    const bool per_triangle = options.triangle_materials;
    std::vector<uint32_t>& ids = per_triangle ? out.triangle_materials : out.material_ids;
    ids.resize(prims.size() * (per_triangle ? 2 : 1));
    for (uint64_t l = 0; l < leaf_count(); ++l) {
      const BuildNode& node = leaf_node(l);
      for (uint32_t i = 0; i < node.count; ++i) {
        const SourcePrimitive& p = prims[bvh.order[node.first + i]];
        const uint64_t at = out.leaf_begin[l] + i;
        if (!per_triangle) {
          ids[at] = p.material;
          continue;
        }
        ids[2 * at] = p.material;
        ids[2 * at + 1] = p.lone() ? p.material : mesh.triangle_material[p.source_triangle[1]];
      }
    }
  }

  // --keep-ids: hit id k of primitive p is 2p + k in the quantized modes, p in float mode.
  void store_source_triangle_ids() {
    if (!options.keep_ids) return;
    const uint32_t per_primitive = quantized ? 2 : 1;
    out.source_triangle_ids.resize(prims.size() * per_primitive);
    for (uint64_t l = 0; l < leaf_count(); ++l) {
      const BuildNode& node = leaf_node(l);
      for (uint32_t i = 0; i < node.count; ++i) {
        const SourcePrimitive& p = prims[bvh.order[node.first + i]];
        for (uint32_t k = 0; k < per_primitive; ++k)
          out.source_triangle_ids[(out.leaf_begin[l] + i) * per_primitive + k] = p.source_triangle[k];
      }
    }
  }

  // Boxes of the decoded geometry, bottom-up (children are stored after their parent).
  void grow_node_boxes() {
    box.assign(bvh.nodes.size(), Aabb{});
    for (size_t n = bvh.nodes.size(); n-- > 0;) {
      const BuildNode& node = bvh.nodes[n];
      if (node.leaf()) {
        box[n] = leaf_box[leaf_of_node[n]];
      } else {
        box[n] = box[node.child[0]];
        box[n].grow(box[node.child[1]]);
      }
    }
  }

  // "Lone" as the readers decide it (decode.h), over a view of what is being written, so that
  // the compiler cannot count triangles differently from a reader.
  SceneView written_view() const {
    SceneView written;
    written.quantized = quantized;
    written.watertight = watertight;
    written.quads = out.quads.data();
    written.leaf_begin = out.leaf_begin.data();
    written.leaf_high_begin = out.leaf_high_begin.empty() ? nullptr : out.leaf_high_begin.data();
    written.quads_high = out.quads_high.data();
    return written;
  }

  // Triangles of primitive q of leaf l as stored: a quad whose v3 quantized onto v2 keeps only
  // its first triangle (the second had collapsed to zero area).
  uint32_t stored_triangles(const SceneView& written, uint64_t l, uint64_t q) const {
    if (!quantized) return 1;
    return is_lone_primitive(written, uint32_t(l), uint32_t(q)) ? 1 : 2;
  }

  // The header's triangle count is what the file holds, lone quads counted once.
  void count_triangles() {
    if (!quantized) {
      out.triangle_count = out.triangles.size();
      return;
    }
    const SceneView written = written_view();
    std::atomic<uint64_t> count{0};
    parallel_ranges(leaf_count(), options.threads, [&](uint64_t begin, uint64_t end) {
      uint64_t triangles = 0;
      for (uint64_t l = begin; l < end; ++l)
        for (uint64_t q = out.leaf_begin[l]; q < out.leaf_begin[l + 1]; ++q) triangles += stored_triangles(written, l, q);
      count += triangles;
    });
    out.triangle_count = count;
  }

  // The global 16-bit box grid: from the decoded root box's corner, a step just large enough
  // that the top grid value still covers the root's far corner on every axis.
  void place_box_grid() {
    if (!quantized) return;
    for (int a = 0; a < 3; ++a) out.grid_origin[a] = box[0].lo[a];
    out.grid_step = box_grid_step(box[0], out.grid_origin);
  }

  BoxQ16 rounded_box(const Aabb& b) const {
    BoxQ16 q{};
    for (int a = 0; a < 3; ++a) {
      q.lo[a] = quantize_box_lo(out.grid_origin[a], out.grid_step, b.lo[a]);
      q.hi[a] = quantize_box_hi(out.grid_origin[a], out.grid_step, b.hi[a]);
    }
    return q;
  }

  static BoxF32 float_box(const Aabb& b) {
    BoxF32 f{};
    for (int a = 0; a < 3; ++a) {
      f.lo[a] = b.lo[a];
      f.hi[a] = b.hi[a];
    }
    return f;
  }

  NodeInfo info_of(uint32_t n) const { return bvh.nodes[n].leaf() ? kLeafBit | leaf_of_node[n] : pair_of[n]; }

  // Child `slot` of pair `pair` is BVH node `node`, or empty for node < 0. Quantized boxes are
  // rounded outward onto the grid, so they stay conservative.
  void set_child(uint32_t pair, int slot, int64_t node) {
    static const BoxQ16 empty_q16{{kQuantizedBoxMax, kQuantizedBoxMax, kQuantizedBoxMax}, {0, 0, 0}};
    static const BoxF32 empty_f32{{INFINITY, INFINITY, INFINITY}, {-INFINITY, -INFINITY, -INFINITY}};
    if (quantized) {
      out.pairs_q16[pair].box[slot] = node < 0 ? empty_q16 : rounded_box(box[node]);
      out.pairs_q16[pair].info[slot] = node < 0 ? kEmptyNode : info_of(uint32_t(node));
    } else {
      out.pairs_f32[pair].box[slot] = node < 0 ? empty_f32 : float_box(box[node]);
      out.pairs_f32[pair].info[slot] = node < 0 ? kEmptyNode : info_of(uint32_t(node));
    }
  }

  // Pairs: the children of inner node n go to pair pair_of[n], numbered in depth-first order
  // so that every pair comes after the pair that references it. A tree that is one leaf gets
  // one pair, with the leaf and an empty slot: a reader always starts at pair 0.
  void lay_out_pairs() {
    pair_count = number_pairs(bvh, pair_of);
    if (quantized)
      out.pairs_q16.resize(pair_count);
    else
      out.pairs_f32.resize(pair_count);
    fill_pairs(bvh, pair_of, [&](uint32_t pair, int slot, int64_t node) { set_child(pair, slot, node); });
    out.tree_depth = std::max(1u, bvh.depth - 1);
  }

  // SAH over the boxes the runtimes will test: decoded from the pairs just written, so the
  // figure includes what outward rounding cost.
  void report_sah_cost() {
    if (!report) return;
    const double root_area = std::max(box[0].half_area(), std::numeric_limits<double>::min());
    const SceneView written = written_view();
    double cost = 0;
    auto decoded_area = [&](uint32_t pair, int slot) {
      Aabb b;
      if (quantized) {
        decode_box(out.pairs_q16[pair].box[slot], out.grid_origin, out.grid_step, b.lo, b.hi);
      } else {
        for (int a = 0; a < 3; ++a) {
          b.lo[a] = out.pairs_f32[pair].box[slot].lo[a];
          b.hi[a] = out.pairs_f32[pair].box[slot].hi[a];
        }
      }
      return b.half_area() / root_area;
    };
    for (uint32_t p = 0; p < pair_count; ++p)
      for (int slot = 0; slot < 2; ++slot) {
        const NodeInfo info = quantized ? out.pairs_q16[p].info[slot] : out.pairs_f32[p].info[slot];
        if (info == kEmptyNode) continue;
        if (info & kLeafBit) {
          const uint32_t l = info & kNodeIndexMask;
          uint32_t triangles = 0;
          for (uint32_t i = out.leaf_begin[l]; i < out.leaf_begin[l + 1]; ++i)
            triangles += stored_triangles(written, l, i);
          cost += decoded_area(p, slot) * triangles;
        } else {
          cost += decoded_area(p, slot);
        }
      }
    report->sah_cost = 1.0 + cost;  // the root's own traversal step
  }
};

// The wide tree's leaf groups as a tree of leaves only, which the Quantizer's leaf stages
// encode: group g is node g of `groups`, its primitives the node's leaf children's, slot by slot.
struct WideGroups {
  Bvh groups;
  std::vector<uint32_t> group_of;                       // per wide node, or kInvalidId
  std::vector<std::array<uint8_t, kWideNodeWidth>> offset;  // per wide node and leaf slot

  explicit WideGroups(const WideTree& t) : group_of(t.nodes.size(), kInvalidId), offset(t.nodes.size()) {
    groups.order.reserve(t.order.size());
    for (size_t i = 0; i < t.nodes.size(); ++i) {
      const WideBuildNode& n = t.nodes[i];
      BuildNode g;
      g.first = uint32_t(groups.order.size());
      for (uint32_t c = 0; c < n.child_count; ++c) {
        if (!n.child[c].leaf) continue;
        offset[i][c] = uint8_t(groups.order.size() - g.first);
        for (uint32_t p = 0; p < n.child[c].count; ++p) groups.order.push_back(t.order[n.child[c].index + p]);
      }
      g.count = uint32_t(groups.order.size()) - g.first;
      if (g.count == 0) continue;
      for (uint32_t c = 0; c < n.child_count; ++c)
        if (n.child[c].leaf) g.box.grow(n.child[c].box);  // the group's own primitives
      group_of[i] = uint32_t(groups.nodes.size());
      groups.nodes.push_back(g);
    }
    groups.depth = 1;
  }
};

}  // namespace

EncodedScene quantize_wide(const SourceMesh& mesh, const QuadPairing& pairing, const WideTree& wide,
                           const QuantizeOptions& options, QuantizeReport* report) {
  if (options.mode != Mode::Watertight) throw std::invalid_argument("wide nodes are written in watertight mode only");
  const WideGroups g(wide);
  Quantizer q(mesh, pairing, g.groups, options, report);
  q.order_leaves();
  q.allocate_sections();
  q.reached(0.4);  // the lattice plan (watertight)
  q.encode_leaves();
  q.reached(0.7);
  q.store_material_ids();
  q.store_source_triangle_ids();
  q.count_triangles();
  EncodedScene& out = q.out;
  if (out.max_leaf_primitives > max_leaf_primitives_limit(true))
    throw std::invalid_argument("a wide node's leaves hold " + std::to_string(out.max_leaf_primitives) +
                                " quads, more than the format's " + std::to_string(max_leaf_primitives_limit(true)));
  SceneView written = q.written_view();
  written.lattice = &out.lattice;
  written.leaf_lattice = out.leaf_lattice.data();

  // Boxes of the decoded geometry: each leaf child's from its decoded quads (in parallel),
  // then each node's, children before parents (they are stored after them).
  std::vector<Aabb> node_box(wide.nodes.size());
  std::vector<std::array<Aabb, kWideNodeWidth>> child_box(wide.nodes.size());
  parallel_for(wide.nodes.size(), options.threads, [&](uint64_t i) {
    const WideBuildNode& n = wide.nodes[i];
    for (uint32_t c = 0; c < n.child_count; ++c) {
      if (!n.child[c].leaf) continue;
      Aabb b;
      const uint32_t group = g.group_of[i];
      const uint32_t first = out.leaf_begin[group] + g.offset[i][c];
      for (uint32_t p = first; p < first + n.child[c].count; ++p)
        for (int k = 0; k < 4; ++k) {
          float v[3];
          decode_quad_vertex(written, group, p, k, v);
          b.grow(v);
        }
      child_box[i][c] = b;
    }
  });
  for (size_t i = wide.nodes.size(); i-- > 0;) {
    const WideBuildNode& n = wide.nodes[i];
    for (uint32_t c = 0; c < n.child_count; ++c) {
      if (!n.child[c].leaf) child_box[i][c] = node_box[n.child[c].index];
      node_box[i].grow(child_box[i][c]);
    }
  }
  // The header's global box grid bounds the root as in a pair tree (readers that place rays
  // by it, and the checks, need it), though wide nodes decode in their own frames.
  for (int a = 0; a < 3; ++a) out.grid_origin[a] = node_box[0].lo[a];
  out.grid_step = box_grid_step(node_box[0], out.grid_origin);
  out.wide_nodes.resize(wide.nodes.size());
  parallel_for(wide.nodes.size(), options.threads, [&](uint64_t i) {
    const WideBuildNode& n = wide.nodes[i];
    const WideFrame frame = wide_frame(node_box[i]);
    WideNodeQ8& w = out.wide_nodes[i];
    w = WideNodeQ8{};
    w.group = g.group_of[i];
    w.child_base = kInvalidId;
    for (int a = 0; a < 3; ++a) {
      w.origin[a] = frame.origin[a];
      w.exponent[a] = frame.exponent[a];
    }
    for (uint32_t c = 0; c < n.child_count; ++c) {
      const QuantizedChildBox qb = quantize_child_box(frame, child_box[i][c]);
      for (int a = 0; a < 3; ++a) {
        w.lo[a][c] = qb.lo[a];
        w.hi[a][c] = qb.hi[a];
      }
      if (n.child[c].leaf) {
        w.leaf_meta[c] = uint8_t(n.child[c].count);  // its offset: the slots before it (WideGroups)
      } else {
        w.inner_mask |= uint8_t(1u << c);
        if (w.child_base == kInvalidId) w.child_base = n.child[c].index;
      }
    }
    if (w.child_base == kInvalidId) w.child_base = 0;
  });
  out.tree_depth = wide.depth;
  q.reached(0.9);
  if (report) {
    // SAH over the boxes the runtimes test, as for a pair tree: 1 for the root, then each
    // child's decoded area relative to the root's, times its triangles for a leaf.
    // Each child's term in parallel, then the sum in node and slot order (the same sum for
    // every thread count).
    const double root_area = std::max(node_box[0].half_area(), std::numeric_limits<double>::min());
    std::vector<std::array<double, kWideNodeWidth>> term(wide.nodes.size());
    parallel_for(wide.nodes.size(), options.threads, [&](uint64_t i) {
      for (uint32_t c = 0; c < wide.nodes[i].child_count; ++c) {
        const WideNodeQ8& w = out.wide_nodes[i];
        Aabb decoded;
        decode_wide_box(w, c, decoded.lo, decoded.hi);
        const double area = decoded.half_area() / root_area;
        if (!wide.nodes[i].child[c].leaf) {
          term[i][c] = area;
          continue;
        }
        const uint32_t first = out.leaf_begin[w.group] + wide_leaf_offset(w, c);
        uint32_t triangles = 0;
        for (uint32_t p = first; p < first + wide.nodes[i].child[c].count; ++p)
          triangles += q.stored_triangles(written, w.group, p);
        term[i][c] = area * triangles;
      }
    });
    double cost = 1.0;
    for (size_t i = 0; i < wide.nodes.size(); ++i)
      for (uint32_t c = 0; c < wide.nodes[i].child_count; ++c) cost += term[i][c];
    report->sah_cost = cost;
  }
  return std::move(q.out);
}

EncodedScene quantize(const SourceMesh& mesh, const QuadPairing& pairing, const Bvh& bvh,
                      const QuantizeOptions& options, QuantizeReport* report) {
  Quantizer q(mesh, pairing, bvh, options, report);
  q.order_leaves();
  q.allocate_sections();
  q.reached(0.4);  // the lattice plan (watertight)
  q.encode_leaves();
  q.reached(0.7);
  q.store_material_ids();
  q.store_source_triangle_ids();
  q.grow_node_boxes();
  q.count_triangles();
  q.place_box_grid();
  q.lay_out_pairs();
  q.report_sah_cost();
  return std::move(q.out);
}

}  // namespace qbvh16::compiler
