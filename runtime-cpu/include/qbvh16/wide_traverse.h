// wide_traverse.h - the CPU runtime's closest-hit traversal of the four-wide view (wide_bvh.h).
//
// Four boxes per step, tested by the one slab test written for both runtimes (intersect.h),
// instantiated on four lanes; leaves are intersected by the layouts of traverse.h. Children hit
// are taken nearest first: leaves at once, inner nodes onto the stack. Boxes are culled against
// the best hit exactly as in the binary traversal (cull_distance), so the result is the closest
// hit of spec/qbvh16.md 8.4, the same bits as trace_layout. CPU only.
#pragma once

#include <cstdint>

#include "qbvh16/lanes4.h"
#include "qbvh16/traverse.h"
#include "qbvh16/wide_bvh.h"

namespace qbvh16 {

// The four children's boxes of a node, decoded: the 16-bit grid coordinates as decode_box does,
// lane by lane; float boxes as stored.
inline void load_wide_boxes(const SceneView& s, const WideNodeQ16& node, Lanes4 lo[3], Lanes4 hi[3]) {
  const Lanes4 step(s.grid_step);
  for (int a = 0; a < 3; ++a) {
    const Lanes4 origin(s.grid_origin[a]);
    lo[a] = decode_box_coordinate<Lanes4>(origin, step, Lanes4::from_u16(node.lo[a]));
    hi[a] = decode_box_coordinate<Lanes4>(origin, step, Lanes4::from_u16(node.hi[a]));
  }
}

inline void load_wide_boxes(const SceneView&, const WideNodeF32& node, Lanes4 lo[3], Lanes4 hi[3]) {
  for (int a = 0; a < 3; ++a) {
    lo[a] = Lanes4::load(node.lo[a]);
    hi[a] = Lanes4::load(node.hi[a]);
  }
}

// A leaf's primitives, one by one, as the binary traversal tests them.
template <class Layout>
struct WideLeaf {
  static void intersect(const SceneView& s, uint32_t leaf, const RayPrecomp& r, HitRecorder& rec) {
    const typename Layout::LeafState l = Layout::open_leaf(s, leaf);
    for (uint32_t p = l.begin; p < l.end; ++p) Layout::intersect_primitive(s, l, p, r, rec);
  }
};

// Paper mode: a quad's four corners are decoded and sheared in four lanes, with the formulas of
// decode.h and intersect.h (each lane computes what QuantizedLayout computes for that corner),
// and a quad whose corners are separated from the ray is dropped at once. The others' triangles
// are tested from the lanes' values by the shared triangle test.
template <>
struct WideLeaf<QuantizedLayout> {
  static bool separated(const ShearedT<Lanes4>& c) {
    const Lanes4 zero(0.0f);
    return (c.x > zero).bits() == 15 || (c.x < zero).bits() == 15 || (c.y > zero).bits() == 15 ||
           (c.y < zero).bits() == 15;
  }

  static void intersect(const SceneView& s, uint32_t leaf, const RayPrecomp& r, HitRecorder& rec) {
    const QuantizedLayout::LeafState l = QuantizedLayout::open_leaf(s, leaf);
    const Lanes4 scale(l.cube.scale);
    const Lanes4 centre_kx(l.cube.centre[r.kx]), centre_ky(l.cube.centre[r.ky]), centre_kz(l.cube.centre[r.kz]);
    // The leaf's quads span up to six cache lines: ask for all of them before the first stalls.
    const char* first = reinterpret_cast<const char*>(s.quads + l.begin);
    const char* last = reinterpret_cast<const char*>(s.quads + l.end) - 1;
    for (const char* line = first; line <= last; line += 64) prefetch(line);
    prefetch(last);
    for (uint32_t q = l.begin; q < l.end; ++q) {
      const QuadQ16& quad = s.quads[q];
      const int16_t* v = &quad.v[0][0];
      const ShearedT<Lanes4> c = shear_permuted<Lanes4>(
          r, decode_vertex_coordinate<Lanes4>(centre_kx, scale, Lanes4::from_i16_stride3(v + r.kx)),
          decode_vertex_coordinate<Lanes4>(centre_ky, scale, Lanes4::from_i16_stride3(v + r.ky)),
          decode_vertex_coordinate<Lanes4>(centre_kz, scale, Lanes4::from_i16_stride3(v + r.kz)));
      if (separated(c)) continue;
      float x[4], y[4], z[4];
      c.x.store(x);
      c.y.store(y);
      c.z.store(z);
      const ShearedVertex p[4] = {{x[0], y[0], z[0]}, {x[1], y[1], z[1]}, {x[2], y[2], z[2]}, {x[3], y[3], z[3]}};
      rec.record_quad(r, p, is_lone_triangle(quad), q);
    }
  }
};

template <class Layout, class Node>
Hit trace_wide_layout(const SceneView& s, const Node* nodes, const Ray& ray) {
  HitRecorder rec = HitRecorder::start(ray, false);
  RayPrecomp r;
  if (!prepare_ray(ray, &r)) return rec.best;
  const Lanes4 org[3] = {Lanes4(r.org[0]), Lanes4(r.org[1]), Lanes4(r.org[2])};
  const Lanes4 inv_dir[3] = {Lanes4(r.inv_dir[0]), Lanes4(r.inv_dir[1]), Lanes4(r.inv_dir[2])};
  const Lanes4 tmin(r.tmin);

  struct PendingNode {
    uint32_t node;
    float t_entry;
  };
  // A node pushes at most three children and the tree is at most kMaxTreeDepth deep.
  PendingNode stack[3 * kMaxTreeDepth + 1];
  int stack_size = 0;
  uint32_t node_index = 0;
  // The nearest pending subtree that can still hold a hit, into node_index; false if none.
  auto pop = [&]() {
    while (stack_size > 0) {
      const PendingNode e = stack[--stack_size];
      if (e.t_entry <= rec.cull) {
        node_index = e.node;
        return true;
      }
    }
    return false;
  };
  for (;;) {
    const Node& node = nodes[node_index];
    Lanes4 lo[3], hi[3];
    load_wide_boxes(s, node, lo, hi);
    Lanes4 entry4;
    int hit = intersect_slabs<Lanes4>(org, inv_dir, tmin, lo, hi, Lanes4(rec.cull), &entry4).bits();
    hit &= ~empty_lanes(node.child);
    float t_entry[4];
    entry4.store(t_entry);
    if (hit == 0) {
      if (!pop()) return rec.best;
      continue;
    }
    if ((hit & (hit - 1)) == 0) {  // one child entered, the most common case: no ordering
      const int i = (hit & 1) ? 0 : (hit & 2) ? 1 : (hit & 4) ? 2 : 3;
      if (!(node.child[i] & kLeafBit)) {
        node_index = node.child[i];
        continue;
      }
      WideLeaf<Layout>::intersect(s, node.child[i] & kNodeIndexMask, r, rec);
      if (!pop()) return rec.best;
      continue;
    }

    // The children hit, nearest first (on a tie, the lower lane).
    int order[4];
    int count = 0;
    for (int i = 0; i < 4; ++i) {
      if (!(hit & (1 << i))) continue;
      int k = count++;
      for (; k > 0 && t_entry[i] < t_entry[order[k - 1]]; --k) order[k] = order[k - 1];
      order[k] = i;
    }
    // Leaves at once, nearest first; each only while the cull distance has not passed it.
    for (int k = 0; k < count; ++k) {
      const int i = order[k];
      if (!(node.child[i] & kLeafBit) || t_entry[i] > rec.cull) continue;
      WideLeaf<Layout>::intersect(s, node.child[i] & kNodeIndexMask, r, rec);
    }
    // Inner children: the nearest is visited next, the others wait on the stack, farther below.
    int next = -1;
    for (int k = count - 1; k >= 0; --k) {
      const int i = order[k];
      if ((node.child[i] & kLeafBit) || t_entry[i] > rec.cull) continue;
      prefetch(nodes + node.child[i]);
      if (next >= 0) stack[stack_size++] = {node.child[next], t_entry[next]};
      next = i;
    }
    if (next >= 0) {
      node_index = node.child[next];
      continue;
    }
    if (!pop()) return rec.best;
  }
}

// Closest hit of a world-space ray through the wide view, moved into the scene's frame and back
// as trace() does.
inline Hit trace_wide(const SceneView& s, const WideBvh& wide, const Ray& ray) {
  const Ray local = ray_to_local(s, ray);
  Hit hit;
  if (!s.quantized)
    hit = trace_wide_layout<FloatLayout>(s, wide.f32.data(), local);
  else if (s.watertight)
    hit = trace_wide_layout<WatertightLayout>(s, wide.q16.data(), local);
  else
    hit = trace_wide_layout<QuantizedLayout>(s, wide.q16.data(), local);
  return hit_to_world(s, ray, hit);
}

}  // namespace qbvh16
