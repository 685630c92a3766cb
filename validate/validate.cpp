// validate.cpp - integrity and exact conservativeness checks.
#include "validate.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>

#include "qbvh16/detail/decode.h"
#include "qbvh16/detail/file_buffer.h"
#include "qbvh16/detail/file_check.h"
#include "qbvh16/detail/format.h"
#include "qbvh16/detail/scene_frame.h"
#include "qbvh16/detail/traverse.h"
#include "qbvh16/scene.h"

namespace qbvh16::validate {
namespace {

struct Box {
  float lo[3], hi[3];
};

bool contains(const Box& outer, const Box& inner) {
  for (int a = 0; a < 3; ++a)
    if (!(outer.lo[a] <= inner.lo[a] && inner.hi[a] <= outer.hi[a])) return false;
  return true;
}

bool contains(const Box& outer, const float p[3]) {
  for (int a = 0; a < 3; ++a)
    if (!(outer.lo[a] <= p[a] && p[a] <= outer.hi[a])) return false;
  return true;
}

std::string str(uint64_t v) { return std::to_string(v); }

class Checker {
 public:
  Checker(const FileCheck& check, Report& report) : c_(check), v_(check.view), r_(report) {}

  void run() {
    const FileHeader& h = c_.header;
    Box root{};
    if (v_.quantized) {
      for (int a = 0; a < 3; ++a) {
        root.lo[a] = decode_box_coordinate(v_.grid_origin[a], v_.grid_step, 0);
        root.hi[a] = decode_box_coordinate(v_.grid_origin[a], v_.grid_step, kQuantizedBoxMax);
      }
    } else {
      for (int a = 0; a < 3; ++a) {
        root.lo[a] = -__builtin_huge_valf();
        root.hi[a] = __builtin_huge_valf();
      }
    }
    reached_.assign(h.primitive_count, 0);
    if (v_.wide_nodes)
      walk_wide(0, 1);
    else
      walk(0, root, 1);
    uint64_t unreached = 0;
    for (uint8_t n : reached_) unreached += n == 0;
    if (unreached) fail(str(unreached) + " primitives are not reachable from the root");
  }

  // The box of every decoded vertex run() visited, in the file's local space.
  const Box& vertex_bounds() const { return vertices_; }

 private:
  void fail(std::string s) {
    if (r_.failures.size() < 100) r_.failures.push_back(std::move(s));
  }

  Box child_box(uint32_t pair, int c) const {
    Box b{};
    if (v_.quantized) {
      decode_box(v_.pairs_q16[pair].box[c], v_.grid_origin, v_.grid_step, b.lo, b.hi);
    } else {
      std::memcpy(b.lo, v_.pairs_f32[pair].box[c].lo, sizeof b.lo);
      std::memcpy(b.hi, v_.pairs_f32[pair].box[c].hi, sizeof b.hi);
    }
    return b;
  }

  NodeInfo info(uint32_t pair, int c) const {
    return v_.quantized ? v_.pairs_q16[pair].info[c] : v_.pairs_f32[pair].info[c];
  }

  // Depth is bounded by check_file (kMaxTreeDepth), so the recursion is too.
  void walk(uint32_t pair, const Box& parent, uint32_t depth) {
    for (int c = 0; c < 2; ++c) {
      const NodeInfo i = info(pair, c);
      if (i == kEmptyNode) continue;
      const Box box = child_box(pair, c);
      ++r_.boxes_checked;
      const std::string where = "node pair " + str(pair) + " child " + str(c);
      if (!contains(parent, box)) fail(where + ": box is not inside its parent's box");
      if (i & kLeafBit)
        check_leaf(i & kNodeIndexMask, box, where);
      else if (depth < kMaxTreeDepth)
        walk(i, box, depth + 1);
    }
  }

  // Wide nodes (1.3): each child's 8-bit box decoded in the node's frame, as the runtimes do,
  // must hold all the geometry below it (the decoded vertices of its leaves). A child's box
  // need not lie inside its parent's: each is rounded outward in its own frame, and a ray that
  // misses a box may skip only what that box holds. Returns the box of the subtree's vertices.
  Box walk_wide(uint32_t node, uint32_t depth) {
    const WideNodeQ8& n = v_.wide_nodes[node];
    Box below{{kInfinity, kInfinity, kInfinity}, {-kInfinity, -kInfinity, -kInfinity}};
    for (uint32_t c = 0; c < kWideNodeWidth; ++c) {
      const bool is_inner = (n.inner_mask >> c) & 1u;
      if (!is_inner && n.leaf_meta[c] == 0) continue;
      Box box{};
      decode_wide_box(n, c, box.lo, box.hi);
      ++r_.boxes_checked;
      const std::string where = "wide node " + str(node) + " child " + str(c);
      Box held{};
      if (is_inner) {
        if (depth >= kMaxTreeDepth) continue;
        held = walk_wide(wide_inner_child(n, c), depth + 1);
        if (!contains(box, held)) fail(where + ": box does not hold the geometry below it");
      } else {
        const uint32_t first = v_.leaf_begin[n.group] + wide_leaf_offset(n, c);
        held = check_primitives(n.group, first, first + n.leaf_meta[c], box, where);
      }
      for (int a = 0; a < 3; ++a) {
        below.lo[a] = std::min(below.lo[a], held.lo[a]);
        below.hi[a] = std::max(below.hi[a], held.hi[a]);
      }
    }
    return below;
  }

  void check_leaf(uint32_t leaf, const Box& box, const std::string& where) {
    check_primitives(leaf, v_.leaf_begin[leaf], v_.leaf_begin[leaf + 1], box, where);
  }

  // Primitives [first, end) of a leaf, against the box that holds them; the box of their
  // decoded vertices.
  Box check_primitives(uint32_t leaf, uint32_t first, uint32_t end, const Box& box, const std::string& where) {
    Box held{{kInfinity, kInfinity, kInfinity}, {-kInfinity, -kInfinity, -kInfinity}};
    auto grow = [&](const float p[3]) {
      for (int a = 0; a < 3; ++a) {
        held.lo[a] = std::min(held.lo[a], p[a]);
        held.hi[a] = std::max(held.hi[a], p[a]);
        vertices_.lo[a] = std::min(vertices_.lo[a], p[a]);
        vertices_.hi[a] = std::max(vertices_.hi[a], p[a]);
      }
    };
    uint64_t outside = 0;
    for (uint32_t p = first; p < end; ++p) {
      if (reached_[p]++) fail("primitive " + str(p) + " is reached more than once");
      ++r_.primitives_reached;
      if (v_.quantized) {
        for (int k = 0; k < 4; ++k) {
          float q[3];
          decode_quad_vertex(v_, leaf, p, k, q);
          outside += !contains(box, q);
          grow(q);
          ++r_.vertices_checked;
        }
      } else {
        for (int k = 0; k < 3; ++k) {
          outside += !contains(box, v_.triangles[p].v[k]);
          grow(v_.triangles[p].v[k]);
          ++r_.vertices_checked;
        }
      }
    }
    if (outside)
      fail(where + " (leaf " + str(leaf) + "): " + str(outside) + " decoded vertices lie outside its box");
    return held;
  }

  const FileCheck& c_;
  const SceneView& v_;
  Report& r_;
  std::vector<uint8_t> reached_;
  Box vertices_{{kInfinity, kInfinity, kInfinity}, {-kInfinity, -kInfinity, -kInfinity}};
};

// An instanced scene (1.5): each object checked as a file of its own (its failures prefixed
// with its name), then the instance tree: every box inside its parent's, and each instance's
// box holding its object's decoded vertices where to_world puts them. Those are bounded by the
// eight corners of the object's vertex box moved by to_world (an affine map keeps a point of a
// box inside the hull of the box's moved corners), computed in double and compared exactly.
// to_object, which the traversal applies to rays, must be to_world's inverse up to float
// rounding.
class InstancedChecker {
 public:
  InstancedChecker(const FileCheck& check, Report& report) : c_(check), r_(report) {}

  void run() {
    for (size_t k = 0; k < c_.objects.size(); ++k) {
      Report object;
      Checker checker(c_.objects[k], object);
      checker.run();
      Box b = checker.vertex_bounds();
      double lo[3], hi[3];
      point_to_world(c_.objects[k].view, b.lo, lo);
      point_to_world(c_.objects[k].view, b.hi, hi);
      object_bounds_.push_back({{lo[0], lo[1], lo[2]}, {hi[0], hi[1], hi[2]}});
      for (const std::string& f : object.failures) fail("object " + str(k) + ": " + f);
      r_.boxes_checked += object.boxes_checked;
      r_.vertices_checked += object.vertices_checked;
      r_.primitives_reached += object.primitives_reached;
    }
    reached_.assign(c_.header.leaf_count, 0);
    const Box everything{{-kInfinity, -kInfinity, -kInfinity}, {kInfinity, kInfinity, kInfinity}};
    walk(0, everything, 1);
    uint64_t unreached = 0;
    for (uint8_t n : reached_) unreached += n == 0;
    if (unreached) fail(str(unreached) + " instances are not reachable from the root");
    for (uint32_t i = 0; i < c_.header.leaf_count; ++i) check_inverse(i);
  }

 private:
  struct DoubleBox {
    double lo[3], hi[3];
  };

  void fail(std::string s) {
    if (r_.failures.size() < 100) r_.failures.push_back(std::move(s));
  }

  void walk(uint32_t pair, const Box& parent, uint32_t depth) {
    const NodePairF32& p = c_.view.pairs_f32[pair];
    for (int c = 0; c < 2; ++c) {
      if (p.info[c] == kEmptyNode) continue;
      Box box{};
      std::memcpy(box.lo, p.box[c].lo, sizeof box.lo);
      std::memcpy(box.hi, p.box[c].hi, sizeof box.hi);
      ++r_.boxes_checked;
      const std::string where = "instance tree pair " + str(pair) + " child " + str(c);
      if (!contains(parent, box)) fail(where + ": box is not inside its parent's box");
      if (p.info[c] & kLeafBit)
        check_instance(p.info[c] & kNodeIndexMask, box, where);
      else if (depth < kMaxTreeDepth)
        walk(p.info[c], box, depth + 1);
    }
  }

  void check_instance(uint32_t i, const Box& box, const std::string& where) {
    if (reached_[i]++) fail("instance " + str(i) + " is reached more than once");
    ++r_.primitives_reached;
    const InstanceRecord& inst = c_.instances[i];
    const DoubleBox& ob = object_bounds_[inst.object];
    for (int corner = 0; corner < 8; ++corner) {
      const double p[3] = {(corner & 1) ? ob.hi[0] : ob.lo[0], (corner & 2) ? ob.hi[1] : ob.lo[1],
                           (corner & 4) ? ob.hi[2] : ob.lo[2]};
      for (int a = 0; a < 3; ++a) {
        const double w = double(inst.to_world[a][0]) * p[0] + double(inst.to_world[a][1]) * p[1] +
                         double(inst.to_world[a][2]) * p[2] + double(inst.to_world[a][3]);
        if (!(double(box.lo[a]) <= w && w <= double(box.hi[a]))) {
          fail(where + " (instance " + str(i) + "): its box does not hold its object where to_world puts it");
          return;
        }
      }
    }
  }

  // to_object * to_world, in double, is the identity to within float rounding: each entry
  // within 2^-16 of the identity's, relative to the magnitudes multiplied and added.
  void check_inverse(uint32_t i) {
    const InstanceRecord& inst = c_.instances[i];
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 4; ++c) {
        double sum = c == 3 ? double(inst.to_object[r][3]) : 0.0;
        double scale = c == 3 ? std::abs(double(inst.to_object[r][3])) : 0.0;
        for (int k = 0; k < 3; ++k) {
          sum += double(inst.to_object[r][k]) * double(inst.to_world[k][c]);
          scale += std::abs(double(inst.to_object[r][k]) * double(inst.to_world[k][c]));
        }
        const double expected = (c == r) ? 1.0 : 0.0;
        if (!(std::abs(sum - expected) <= 0x1p-16 * std::max(scale, 1.0))) {
          fail("instance " + str(i) + ": to_object is not the inverse of to_world");
          return;
        }
      }
  }

  const FileCheck& c_;
  Report& r_;
  std::vector<DoubleBox> object_bounds_;
  std::vector<uint8_t> reached_;
};

// Problems that mean the bytes are not a qbvh16 file of a version we can read at all.
bool is_unusable(const std::string& problem) {
  return problem.rfind("file is ", 0) == 0 || problem.rfind("not a qbvh16 file", 0) == 0 ||
         problem.rfind("format version", 0) == 0;
}

// THE place where cracks become failures: only a file that claims to be watertight promises
// that shared vertices decode to one point. Paper mode is known to crack, float mode cannot.
void apply_watertight_claim(Report& r) {
  if (!r.watertight_claimed || !r.cracks) return;
  const CrackReport& c = *r.cracks;
  char gap[32];
  std::snprintf(gap, sizeof gap, "%.9g", c.max_gap);
  if (c.gaps > 0)
    r.failures.push_back(str(c.gaps) + " shared vertices decode to different points (max gap " + gap + ")");
  if (c.leaks > 0)
    r.failures.push_back(str(c.leaks) + " of " + str(c.rays_tested) +
                         " rays aimed at shared edges and vertices leak through");
}

}  // namespace

nlohmann::json Report::to_json() const {
  nlohmann::json j;
  j["file"] = file;
  j["valid"] = valid();
  j["usable"] = usable;
  j["failures"] = failures;
  j["checked"] = {{"node_pairs", node_pairs},     {"leaves", leaves},
                  {"primitives", primitives},     {"triangles", triangles},
                  {"boxes", boxes_checked},       {"vertices", vertices_checked},
                  {"primitives_reached", primitives_reached}};
  j["watertight_claimed"] = watertight_claimed;
  j["cracks"] = nullptr;  // measured against the source mesh (qbvh16 validate --source)
  if (cracks) {
    j["cracks"] = cracks->to_json();
    // The headline figures, at the top level too.
    j["gaps"] = cracks->gaps;
    j["max_gap"] = cracks->max_gap;
    j["leaks"] = cracks->leaks;
    j["rays_tested"] = cracks->rays_tested;
  }
  return j;
}

Report validate_bytes(const uint8_t* data, uint64_t size, const std::string& name) {
  Report r;
  r.file = name;
  const FileCheck check = check_file(data, size);
  r.usable = !(check.problems.size() == 1 && is_unusable(check.problems.front()));
  for (const std::string& p : check.problems) r.failures.push_back(p);
  if (!r.usable || !check.ok()) return r;
  r.node_pairs = check.header.node_pair_count;
  r.leaves = check.header.leaf_count;
  r.primitives = check.header.primitive_count;
  r.triangles = check.header.triangle_count;
  r.watertight_claimed = (check.header.feature_flags & kFeatureWatertight) != 0;
  if (check.view.instanced)
    InstancedChecker(check, r).run();
  else
    Checker(check, r).run();
  return r;
}

namespace {

// Reads the file and hands its bytes to `check`; a file that cannot be read is unusable.
template <class Check>
Report with_file(const std::string& path, const Check& check) {
  FileBuffer buffer;
  try {
    buffer = FileBuffer::read(path);
  } catch (const LoadError& e) {
    Report r;
    r.file = path;
    // The report names the file already; keep the problem only.
    std::string what = e.what();
    if (what.rfind(path + ": ", 0) == 0) what = what.substr(path.size() + 2);
    r.failures.push_back(what);
    return r;
  }
  return check(buffer);
}

}  // namespace

Report validate_file(const std::string& path) {
  return with_file(path, [&](const FileBuffer& b) { return validate_bytes(b.data(), b.size(), path); });
}

Report validate_bytes(const uint8_t* data, uint64_t size, const std::string& name,
                      const SourceGeometry& source, const CrackOptions& options) {
  Report r = validate_bytes(data, size, name);
  // Decoding a damaged file says nothing about cracks; its failures are the report.
  if (!r.valid()) return r;
  if (r.primitives && Scene::from_bytes(data, size, name).instanced()) {
    r.failures.push_back("cracks are measured against a source mesh for one-level files; validate each object "
                         "with the mesh it was compiled from");
    return r;
  }
  r.cracks = measure_cracks(Scene::from_bytes(data, size, name), source, options);
  apply_watertight_claim(r);
  return r;
}

Report validate_file(const std::string& path, const SourceGeometry& source, const CrackOptions& options) {
  return with_file(path, [&](const FileBuffer& b) { return validate_bytes(b.data(), b.size(), path, source, options); });
}

}  // namespace qbvh16::validate
