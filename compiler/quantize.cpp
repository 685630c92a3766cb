// quantize.cpp - leaf encoding, bottom-up decoded boxes, outward box rounding, pair layout.
#include "quantize.h"

#include <cmath>
#include <limits>
#include <stdexcept>

#include "lattice.h"
#include "parallel.h"
#include "qbvh16/decode.h"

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

EncodedScene quantize(const SourceMesh& mesh, const QuadPairing& pairing, const Bvh& bvh,
                      const QuantizeOptions& options, QuantizeReport* report) {
  const Mode mode = options.mode;
  const unsigned threads = options.threads;
  const bool keep_ids = options.keep_ids;
  const std::vector<SourcePrimitive>& prims = pairing.primitives;
  EncodedScene out;
  out.mode = mode;
  const bool paper = is_quantized(mode);  // Q16 boxes and quads: paper and watertight modes
  const bool watertight = mode == Mode::Watertight;

  // Leaves in depth-first order, which is the node order; primitives follow their leaves.
  std::vector<uint32_t> leaf_nodes;
  std::vector<uint32_t> leaf_of_node(bvh.nodes.size(), 0);
  for (uint32_t n = 0; n < bvh.nodes.size(); ++n)
    if (bvh.nodes[n].leaf()) {
      leaf_of_node[n] = uint32_t(leaf_nodes.size());
      leaf_nodes.push_back(n);
    }
  const uint64_t leaf_count = leaf_nodes.size();
  out.leaf_begin.resize(leaf_count + 1);
  uint32_t first = 0;
  for (uint64_t l = 0; l < leaf_count; ++l) {
    out.leaf_begin[l] = first;
    first += bvh.nodes[leaf_nodes[l]].count;
    out.max_leaf_primitives = std::max(out.max_leaf_primitives, bvh.nodes[leaf_nodes[l]].count);
  }
  out.leaf_begin[leaf_count] = first;

  // Encode each leaf and keep the box of what it decodes to.
  std::vector<Aabb> leaf_box(leaf_count);
  std::vector<double> leaf_error(leaf_count, 0.0);
  LatticePlan lattice;
  if (watertight) {
    lattice = plan_lattice(mesh, prims, bvh, leaf_nodes, options.max_lattice_shift);
    out.lattice = lattice.lattice;
    out.leaf_lattice = lattice.leaves;
    out.quads.resize(prims.size());
    // Wide leaves' high halves, compact in leaf order.
    uint32_t wide_count = 0;
    for (uint64_t l = 0; l < leaf_count; ++l)
      if (lattice.wide[l]) wide_count += bvh.nodes[leaf_nodes[l]].count;
    if (wide_count) {
      out.leaf_wide_begin.assign(leaf_count, kInvalidId);
      out.quads_high.resize(wide_count);
      uint32_t next = 0;
      for (uint64_t l = 0; l < leaf_count; ++l)
        if (lattice.wide[l]) {
          out.leaf_wide_begin[l] = next;
          next += bvh.nodes[leaf_nodes[l]].count;
        }
    }
    if (report) report->wide_leaves = std::count(lattice.wide.begin(), lattice.wide.end(), uint8_t(1));
  } else if (paper) {
    out.leaf_decode.resize(leaf_count);
    out.quads.resize(prims.size());
  } else {
    out.triangles.resize(prims.size());
  }
  parallel_for(leaf_count, threads, [&](uint64_t l) {
    const BuildNode& node = bvh.nodes[leaf_nodes[l]];
    const uint32_t* order = bvh.order.data() + node.first;
    Aabb box;
    double error = 0;
    if (watertight) {
      const LeafDecodeLattice& d = out.leaf_lattice[l];
      const bool wide = lattice.wide[l];
      for (uint32_t i = 0; i < node.count; ++i) {
        QuadQ16& quad = out.quads[out.leaf_begin[l] + i];
        QuadQ16* high = wide ? &out.quads_high[out.leaf_wide_begin[l] + i] : nullptr;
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
            decode_wide_lattice_vertex(out.lattice, d, quad.v[k], high->v[k], decoded);
          else
            decode_lattice_vertex(out.lattice, d, quad.v[k], decoded);
          box.grow(decoded);
          error = std::max(error, distance(mesh.positions[v].data(), decoded));
        }
      }
    } else if (paper) {
      const LeafDecodeQ16 d = leaf_cube(mesh, prims, order, node.count);
      out.leaf_decode[l] = d;
      for (uint32_t i = 0; i < node.count; ++i) {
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
    } else {
      for (uint32_t i = 0; i < node.count; ++i) {
        TriangleF32& tri = out.triangles[out.leaf_begin[l] + i];
        for (int k = 0; k < 3; ++k) {
          const auto& p = mesh.positions[prims[order[i]].vertex[k]];
          for (int a = 0; a < 3; ++a) tri.v[k][a] = float(p[a]);
          box.grow(tri.v[k]);
          error = std::max(error, distance(p.data(), tri.v[k]));
        }
      }
    }
    leaf_box[l] = box;
    leaf_error[l] = error;
  });
  if (report) {
    report->max_vertex_error = 0;
    for (double e : leaf_error) report->max_vertex_error = std::max(report->max_vertex_error, e);
  }

  if (mesh.material_count > 1) {
    out.material_ids.resize(prims.size());
    for (uint64_t l = 0; l < leaf_count; ++l) {
      const BuildNode& node = bvh.nodes[leaf_nodes[l]];
      for (uint32_t i = 0; i < node.count; ++i)
        out.material_ids[out.leaf_begin[l] + i] = prims[bvh.order[node.first + i]].material;
    }
  }

  if (keep_ids) {
    // Hit id k of primitive p is 2p + k in the quantized modes, p in float mode.
    const uint32_t per_primitive = paper ? 2 : 1;
    out.source_triangle_ids.resize(prims.size() * per_primitive);
    for (uint64_t l = 0; l < leaf_count; ++l) {
      const BuildNode& node = bvh.nodes[leaf_nodes[l]];
      for (uint32_t i = 0; i < node.count; ++i) {
        const SourcePrimitive& p = prims[bvh.order[node.first + i]];
        for (uint32_t k = 0; k < per_primitive; ++k)
          out.source_triangle_ids[(out.leaf_begin[l] + i) * per_primitive + k] = p.source_triangle[k];
      }
    }
  }

  // Boxes of the decoded geometry, bottom-up (children are stored after their parent).
  std::vector<Aabb> box(bvh.nodes.size());
  for (size_t n = bvh.nodes.size(); n-- > 0;) {
    const BuildNode& node = bvh.nodes[n];
    if (node.leaf()) {
      box[n] = leaf_box[leaf_of_node[n]];
    } else {
      box[n] = box[node.child[0]];
      box[n].grow(box[node.child[1]]);
    }
  }

  // Triangles as stored: a quad whose v3 quantized onto v2 keeps only its first triangle (the
  // second had collapsed to zero area), and the file counts it so.
  out.triangle_count = 0;
  // "Lone" as the readers decide it (decode.h), over a view of what is being written.
  SceneView written;
  written.quantized = paper;
  written.watertight = watertight;
  written.quads = out.quads.data();
  written.leaf_begin = out.leaf_begin.data();
  written.leaf_wide_begin = out.leaf_wide_begin.empty() ? nullptr : out.leaf_wide_begin.data();
  written.quads_high = out.quads_high.data();
  auto lone = [&](uint64_t leaf, uint64_t q) { return is_lone_primitive(written, uint32_t(leaf), uint32_t(q)); };
  if (paper) {
    for (uint64_t l = 0; l < leaf_count; ++l)
      for (uint64_t q = out.leaf_begin[l]; q < out.leaf_begin[l + 1]; ++q) out.triangle_count += lone(l, q) ? 1 : 2;
  } else {
    out.triangle_count = out.triangles.size();
  }

  if (paper) {
    for (int a = 0; a < 3; ++a) out.grid_origin[a] = box[0].lo[a];
    out.grid_step = box_grid_step(box[0], out.grid_origin);
  }

  // Pairs: the children of inner node n go to pair pair_of[n], numbered in depth-first order
  // so that every pair comes after the pair that references it.
  std::vector<uint32_t> pair_of(bvh.nodes.size(), 0);
  uint32_t pair_count = 0;
  for (uint32_t n = 0; n < bvh.nodes.size(); ++n)
    if (!bvh.nodes[n].leaf()) pair_of[n] = pair_count++;
  const bool root_is_leaf = bvh.nodes[0].leaf();
  if (root_is_leaf) pair_count = 1;
  auto info_of = [&](uint32_t n) {
    return bvh.nodes[n].leaf() ? kLeafBit | leaf_of_node[n] : pair_of[n];
  };
  auto quantized_box = [&](const Aabb& b) {
    BoxQ16 q{};
    for (int a = 0; a < 3; ++a) {
      q.lo[a] = quantize_box_lo(out.grid_origin[a], out.grid_step, b.lo[a]);
      q.hi[a] = quantize_box_hi(out.grid_origin[a], out.grid_step, b.hi[a]);
    }
    return q;
  };
  auto float_box = [](const Aabb& b) {
    BoxF32 f{};
    for (int a = 0; a < 3; ++a) {
      f.lo[a] = b.lo[a];
      f.hi[a] = b.hi[a];
    }
    return f;
  };
  const BoxQ16 empty_q16{{kQuantizedBoxMax, kQuantizedBoxMax, kQuantizedBoxMax}, {0, 0, 0}};
  const BoxF32 empty_f32{{INFINITY, INFINITY, INFINITY}, {-INFINITY, -INFINITY, -INFINITY}};
  if (paper)
    out.pairs_q16.resize(pair_count);
  else
    out.pairs_f32.resize(pair_count);
  auto set_child = [&](uint32_t pair, int slot, int64_t node) {
    if (paper) {
      out.pairs_q16[pair].box[slot] = node < 0 ? empty_q16 : quantized_box(box[node]);
      out.pairs_q16[pair].info[slot] = node < 0 ? kEmptyNode : info_of(uint32_t(node));
    } else {
      out.pairs_f32[pair].box[slot] = node < 0 ? empty_f32 : float_box(box[node]);
      out.pairs_f32[pair].info[slot] = node < 0 ? kEmptyNode : info_of(uint32_t(node));
    }
  };
  if (root_is_leaf) {
    set_child(0, 0, 0);
    set_child(0, 1, -1);
  } else {
    for (uint32_t n = 0; n < bvh.nodes.size(); ++n) {
      if (bvh.nodes[n].leaf()) continue;
      set_child(pair_of[n], 0, bvh.nodes[n].child[0]);
      set_child(pair_of[n], 1, bvh.nodes[n].child[1]);
    }
  }
  out.tree_depth = std::max(1u, bvh.depth - 1);

  if (report) {
    // SAH over the boxes the runtimes will test: decoded from the pairs just written.
    const double root_area = std::max(box[0].half_area(), std::numeric_limits<double>::min());
    double cost = 0;
    auto decoded_area = [&](uint32_t pair, int slot) {
      Aabb b;
      if (paper) {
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
        const NodeInfo info = paper ? out.pairs_q16[p].info[slot] : out.pairs_f32[p].info[slot];
        if (info == kEmptyNode) continue;
        if (info & kLeafBit) {
          const uint32_t l = info & kNodeIndexMask;
          uint32_t triangles = 0;
          for (uint32_t i = out.leaf_begin[l]; i < out.leaf_begin[l + 1]; ++i)
            triangles += paper ? (lone(l, i) ? 1 : 2) : 1;
          cost += decoded_area(p, slot) * triangles;
        } else {
          cost += decoded_area(p, slot);
        }
      }
    report->sah_cost = 1.0 + cost;  // the root's own traversal step
  }
  return out;
}

}  // namespace qbvh16::compiler
