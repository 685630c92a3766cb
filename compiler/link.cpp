// link.cpp - writing an instanced scene (format 1.5) from compiled objects: checks, the
// instances' world boxes, the tree over them, and the file streamed section by section.
#include "link.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <exception>
#include <cstring>
#include <fstream>
#include <limits>
#include <thread>

#include <nlohmann/json.hpp>

#include "aabb.h"
#include "qbvh16/detail/crc32.h"
#include "qbvh16/detail/decode.h"
#include "qbvh16/detail/file_check.h"
#include "qbvh16/detail/format.h"
#include "qbvh16/detail/scene_frame.h"
#include "sah_builder.h"

namespace qbvh16::compiler {
namespace {

uint64_t align_up(uint64_t x) { return (x + kSectionAlignment - 1) / kSectionAlignment * kSectionAlignment; }

// The box the object's traversal can find hits in, in its own world space (its frame applied),
// in double: the root's children's boxes as the file stores them, which the validator proves
// hold every decoded triangle.
struct DoubleBox {
  double lo[3] = {INFINITY, INFINITY, INFINITY};
  double hi[3] = {-INFINITY, -INFINITY, -INFINITY};
  void grow(const float l[3], const float h[3]) {
    for (int a = 0; a < 3; ++a) {
      lo[a] = std::min(lo[a], double(l[a]));
      hi[a] = std::max(hi[a], double(h[a]));
    }
  }
};

DoubleBox root_box(const SceneView& v) {
  DoubleBox b;
  float lo[3], hi[3];
  if (v.wide_nodes) {
    const WideNodeQ8& root = v.wide_nodes[0];
    for (uint32_t c = 0; c < kWideNodeWidth; ++c) {
      if (!((root.inner_mask >> c) & 1u) && root.leaf_meta[c] == 0) continue;  // an empty slot
      decode_wide_box(root, c, lo, hi);
      b.grow(lo, hi);
    }
  } else {
    for (int c = 0; c < 2; ++c) {
      if ((v.quantized ? v.pairs_q16[0].info[c] : v.pairs_f32[0].info[c]) == kEmptyNode) continue;
      if (v.quantized) {
        decode_box(v.pairs_q16[0].box[c], v.grid_origin, v.grid_step, lo, hi);
        b.grow(lo, hi);
      } else {
        b.grow(v.pairs_f32[0].box[c].lo, v.pairs_f32[0].box[c].hi);
      }
    }
  }
  for (int a = 0; a < 3; ++a) {  // the frame is a positive scale and a shift per axis
    const float l = float(b.lo[a]), h = float(b.hi[a]);  // exact: they came from floats
    double w[2][3];
    const float pl[3] = {l, l, l}, ph[3] = {h, h, h};
    point_to_world(v, pl, w[0]);
    point_to_world(v, ph, w[1]);
    b.lo[a] = w[0][a];
    b.hi[a] = w[1][a];
  }
  return b;
}

float round_down(double x) {
  float f = float(x);
  if (double(f) > x) f = std::nextafter(f, -INFINITY);
  return f;
}
float round_up(double x) {
  float f = float(x);
  if (double(f) < x) f = std::nextafter(f, INFINITY);
  return f;
}

// The inverse of the affine map m (3x4), in double; false if it is singular or not finite.
bool invert(const double m[3][4], double out[3][4]) {
  const double a = m[0][0], b = m[0][1], c = m[0][2], d = m[1][0], e = m[1][1], f = m[1][2], g = m[2][0],
               h = m[2][1], i = m[2][2];
  const double co[3][3] = {{e * i - f * h, c * h - b * i, b * f - c * e},
                           {f * g - d * i, a * i - c * g, c * d - a * f},
                           {d * h - e * g, b * g - a * h, a * e - b * d}};
  const double det = a * co[0][0] + b * co[1][0] + c * co[2][0];
  if (!std::isfinite(det) || det == 0.0) return false;
  for (int r = 0; r < 3; ++r) {
    for (int k = 0; k < 3; ++k) out[r][k] = co[r][k] / det;
    out[r][3] = -(out[r][0] * m[0][3] + out[r][1] * m[1][3] + out[r][2] * m[2][3]);
  }
  for (int r = 0; r < 3; ++r)
    for (int k = 0; k < 4; ++k)
      if (!std::isfinite(out[r][k])) return false;
  return true;
}

// What link_scene keeps of a checked object.
struct ObjectSummary {
  DoubleBox box;
  uint64_t triangles = 0;
  uint32_t crc = 0;  // of the object's whole file, for ObjectFiles' checksum (crc32_combine)
};

// Checks object k as a reader would (check_file) and summarizes it. An object in memory is
// checked where it is; one read through read() is read whole, once: with `copy_to`, its bytes
// are appended there after their checks, so that linking reads each file once.
ObjectSummary check_object(const LinkObject& o, uint32_t k, const LinkSink* copy_to = nullptr) {
  const std::string name = "object " + std::to_string(k) + " (" + o.name + ")";
  if (o.size < sizeof(FileHeader)) throw LinkError(name + ": " + std::to_string(o.size) + " bytes, not a qbvh16 file");
  std::vector<uint64_t> words;  // 8-byte aligned, as check_file wants
  const uint8_t* bytes = o.resident;
  if (!bytes || reinterpret_cast<uintptr_t>(bytes) % 8 != 0) {
    words.resize((o.size + 7) / 8);
    o.read(0, o.size, reinterpret_cast<uint8_t*>(words.data()));
    bytes = reinterpret_cast<const uint8_t*>(words.data());
  }
  const FileCheck check = check_file(bytes, o.size);
  if (!check.ok()) throw LinkError(check_failure_message(name, check));
  if (check.view.instanced)
    throw LinkError(name + ": an instanced scene; objects are one-level files (two levels at most)");
  if (copy_to) copy_to->append(bytes, o.size);
  return ObjectSummary{root_box(check.view), check.header.triangle_count, crc32(bytes, size_t(o.size))};
}

// The objects in memory checked on `threads` threads at once (they need no more memory); those
// read from files are left to the copy, which checks each as it streams it (check_object). The
// first failure, in object order, is thrown.
std::vector<ObjectSummary> check_resident_objects(const std::vector<LinkObject>& objects, unsigned threads) {
  std::vector<ObjectSummary> summaries(objects.size());
  std::vector<std::exception_ptr> errors(objects.size());
  std::atomic<size_t> next{0};
  auto work = [&] {
    for (size_t k; (k = next.fetch_add(1)) < objects.size();) {
      if (!objects[k].resident) continue;
      try {
        summaries[k] = check_object(objects[k], uint32_t(k));
      } catch (...) {
        errors[k] = std::current_exception();
      }
    }
  };
  if (threads == 0) threads = std::max(1u, std::thread::hardware_concurrency());
  std::vector<std::thread> pool;
  for (unsigned t = 1; t < std::min<size_t>(threads, objects.size()); ++t) pool.emplace_back(work);
  work();
  for (std::thread& t : pool) t.join();
  for (size_t k = 0; k < objects.size(); ++k)
    if (errors[k]) std::rethrow_exception(errors[k]);
  return summaries;
}

// The instance's record: to_world rounded to float, to_object its inverse computed in double and
// rounded. Throws for an object out of range and for a transform that is not finite, singular,
// or whose inverse overflows float; none of these needs the objects, so they fail first.
InstanceRecord make_record(const LinkInstance& in, uint32_t index, uint32_t object_count) {
  const std::string name = "instance " + std::to_string(index);
  if (in.object >= object_count)
    throw LinkError(name + " names object " + std::to_string(in.object) + " of " + std::to_string(object_count));
  InstanceRecord r{};
  double m[3][4];
  for (int row = 0; row < 3; ++row)
    for (int c = 0; c < 4; ++c) {
      r.to_world[row][c] = float(in.to_world[row][c]);
      m[row][c] = double(r.to_world[row][c]);  // the stored map is the one inverted
      if (!std::isfinite(r.to_world[row][c])) throw LinkError(name + ": its transform is not finite in float");
    }
  double inv[3][4];
  if (!invert(m, inv)) throw LinkError(name + ": its transform is singular");
  for (int row = 0; row < 3; ++row)
    for (int c = 0; c < 4; ++c) {
      r.to_object[row][c] = float(inv[row][c]);
      if (!std::isfinite(r.to_object[row][c])) throw LinkError(name + ": its inverse transform overflows float");
    }
  r.object = in.object;
  r.user_id = in.user_id;
  return r;
}

// The instance's world box: its object's box's corners moved by to_world in double, padded, and
// rounded outward to float. The padding covers the rounding of the ray transform (instance_ray
// rounds each product and sum: a few ulps of the coordinates' magnitude) and of the float
// to_world itself, so that a ray that reaches the object through to_object also enters the box.
void instance_box(const InstanceRecord& r, uint32_t index, const DoubleBox& ob, Aabb* world_box, DoubleBox* world_double) {
  double m[3][4];
  for (int row = 0; row < 3; ++row)
    for (int c = 0; c < 4; ++c) m[row][c] = double(r.to_world[row][c]);
  DoubleBox wb;
  for (int corner = 0; corner < 8; ++corner) {
    const double p[3] = {(corner & 1) ? ob.hi[0] : ob.lo[0], (corner & 2) ? ob.hi[1] : ob.lo[1],
                         (corner & 4) ? ob.hi[2] : ob.lo[2]};
    for (int a = 0; a < 3; ++a) {
      const double w = m[a][0] * p[0] + m[a][1] * p[1] + m[a][2] * p[2] + m[a][3];
      wb.lo[a] = std::min(wb.lo[a], w);
      wb.hi[a] = std::max(wb.hi[a], w);
    }
  }
  double magnitude = 0;
  for (int a = 0; a < 3; ++a) magnitude = std::max({magnitude, std::abs(wb.lo[a]), std::abs(wb.hi[a])});
  const double pad = magnitude * 0x1p-16;
  for (int a = 0; a < 3; ++a) {
    wb.lo[a] -= pad;
    wb.hi[a] += pad;
    world_box->lo[a] = round_down(wb.lo[a]);
    world_box->hi[a] = round_up(wb.hi[a]);
    if (!std::isfinite(world_box->lo[a]) || !std::isfinite(world_box->hi[a]))
      throw LinkError("instance " + std::to_string(index) + ": its world box overflows float");
  }
  *world_double = wb;
}

// The instance tree: binary SAH over the world boxes, a leaf an instance, laid out as the float
// mode's pairs (pair 0 the root's children, each pair after the one that references it).
struct InstanceTree {
  std::vector<NodePairF32> pairs;
  uint32_t depth = 1;
};

InstanceTree build_tree(const std::vector<Aabb>& boxes, unsigned threads) {
  BuildOptions options;
  options.max_leaf = 1;
  options.threads = threads;
  const Bvh bvh = build_sah(boxes, options);
  InstanceTree tree;
  std::vector<uint32_t> pair_of;
  tree.pairs.resize(number_pairs(bvh, pair_of));
  fill_pairs(bvh, pair_of, [&](uint32_t pair, int slot, int64_t node) {
    NodePairF32& p = tree.pairs[pair];
    if (node < 0) {
      for (int a = 0; a < 3; ++a) {
        p.box[slot].lo[a] = INFINITY;
        p.box[slot].hi[a] = -INFINITY;
      }
      p.info[slot] = kEmptyNode;
      return;
    }
    const BuildNode& b = bvh.nodes[size_t(node)];
    for (int a = 0; a < 3; ++a) {
      p.box[slot].lo[a] = b.box.lo[a];
      p.box[slot].hi[a] = b.box.hi[a];
    }
    p.info[slot] = b.leaf() ? kLeafBit | bvh.order[b.first] : pair_of[size_t(node)];
  });
  tree.depth = std::max(1u, bvh.depth - 1);
  return tree;
}

}  // namespace

uint64_t link_scene(const std::vector<LinkObject>& objects, const std::vector<LinkInstance>& instances,
                    const LinkOptions& options, const LinkSink& sink) {
  if (objects.empty()) throw LinkError("no objects to link");
  if (instances.empty()) throw LinkError("no instances to link");
  if (objects.size() > kMaxObjects)
    throw LinkError("format limit exceeded: " + std::to_string(objects.size()) + " objects, at most " +
                    std::to_string(kMaxObjects));
  if (instances.size() > kMaxLeaves)
    throw LinkError("format limit exceeded: " + std::to_string(instances.size()) + " instances, at most " +
                    std::to_string(kMaxLeaves));
  // What fails without reading a file, first: the objects in memory, then the transforms.
  std::vector<ObjectSummary> summaries = check_resident_objects(objects, options.threads);
  std::vector<InstanceRecord> records(instances.size());
  for (uint32_t i = 0; i < instances.size(); ++i) records[i] = make_record(instances[i], i, uint32_t(objects.size()));

  nlohmann::json meta;
  meta["generator"] = "qbvh16 link";
  meta["objects"] = nlohmann::json::array();
  for (const LinkObject& o : objects) meta["objects"].push_back(o.name);
  const std::string metadata = meta.dump();

  // Sections in file order; ObjectFiles last, as it is by far the largest and is streamed. The
  // instance tree and records need the objects' boxes, which a file's object gives only once it
  // has been read; so that each file is read once (checked and copied from one read), those two
  // sections are written as zeros and patched once the objects have passed. Their sizes are
  // known before: a binary tree with one instance a leaf has max(1, n - 1) pairs.
  const uint64_t pair_count = std::max<uint64_t>(1, instances.size() - 1);
  std::vector<ObjectEntry> table(objects.size());
  struct Pending {
    SectionType type;
    bool required;
    const void* data;  // null: written later (patched), or ObjectFiles (streamed)
    uint64_t size;
  };
  enum { kTree, kRecords, kTable, kMetadata, kObjects };
  std::vector<Pending> sections = {
      {SectionType::NodePairsF32, true, nullptr, pair_count * sizeof(NodePairF32)},
      {SectionType::Instances, true, nullptr, records.size() * sizeof(InstanceRecord)},
      {SectionType::ObjectTable, true, table.data(), table.size() * sizeof(ObjectEntry)},
      {SectionType::Metadata, false, metadata.data(), metadata.size()},
      {SectionType::ObjectFiles, true, nullptr, 0},
  };
  std::vector<SectionEntry> entries(sections.size());
  uint64_t offset = align_up(sizeof(FileHeader) + sections.size() * sizeof(SectionEntry));
  for (size_t s = 0; s < sections.size(); ++s) {
    if (s == kObjects) {  // the objects, each at an aligned offset of the file
      uint64_t at = offset;
      for (size_t k = 0; k < objects.size(); ++k) {
        at = align_up(at);
        table[k] = ObjectEntry{at, objects[k].size};
        at += objects[k].size;
      }
      sections[s].size = at - offset;
    }
    entries[s] = SectionEntry{uint32_t(sections[s].type), sections[s].required ? uint32_t{kSectionRequired} : 0u,
                              offset, sections[s].size, 0, 0};
    offset = align_up(offset + sections[s].size);
  }
  const uint64_t file_size = entries.back().offset + entries.back().size;

  // The header and table, the tree and the records go first as zeros; the checksums are known
  // once the sections have passed, and these are patched then.
  if (sink.reserve) sink.reserve(file_size);
  std::vector<uint8_t> head(size_t(entries[0].offset), 0);
  sink.append(head.data(), head.size());
  uint64_t written = head.size();
  const std::vector<uint8_t> zeros(kSectionAlignment, 0);
  auto append_zeros = [&](uint64_t n, uint32_t* crc) {
    for (uint64_t left = n; left > 0;) {
      const uint64_t piece = std::min<uint64_t>(left, zeros.size());
      sink.append(zeros.data(), piece);
      if (crc) *crc = crc32(zeros.data(), size_t(piece), *crc);
      left -= piece;
    }
    written += n;
  };
  for (size_t s = 0; s < sections.size(); ++s) {
    append_zeros(entries[s].offset - written, nullptr);
    if (s == kTree || s == kRecords) {
      append_zeros(sections[s].size, nullptr);
    } else if (s != kObjects) {
      sink.append(static_cast<const uint8_t*>(sections[s].data), sections[s].size);
      written += sections[s].size;
      entries[s].crc32 = crc32(sections[s].data, size_t(sections[s].size));
    } else {
      // The payload's checksum from the pieces': the zero gaps' and each object's, computed by
      // its check (the objects' bytes are not read again for it).
      uint32_t crc = 0;
      for (size_t k = 0; k < objects.size(); ++k) {
        append_zeros(table[k].offset - written, &crc);  // the gap before an object is payload
        if (objects[k].resident)
          sink.append(objects[k].resident, objects[k].size);
        else
          summaries[k] = check_object(objects[k], uint32_t(k), &sink);
        written += objects[k].size;
        crc = crc32_combine(crc, summaries[k].crc, objects[k].size);
      }
      entries[s].crc32 = crc;
    }
  }

  // Every object has passed: the instances' boxes, the tree over them, and the patches.
  std::vector<Aabb> boxes(instances.size());
  DoubleBox scene;
  uint64_t triangles = 0;
  for (uint32_t i = 0; i < instances.size(); ++i) {
    DoubleBox world;
    instance_box(records[i], i, summaries[records[i].object].box, &boxes[i], &world);
    for (int a = 0; a < 3; ++a) {
      scene.lo[a] = std::min(scene.lo[a], double(boxes[i].lo[a]));
      scene.hi[a] = std::max(scene.hi[a], double(boxes[i].hi[a]));
    }
    triangles += summaries[records[i].object].triangles;
  }
  const InstanceTree tree = build_tree(boxes, options.threads);
  if (tree.depth > kMaxTreeDepth) throw LinkError("internal error: the instance tree is deeper than the format allows");
  if (tree.pairs.size() != pair_count) throw LinkError("internal error: the instance tree has an unexpected size");
  auto patch_section = [&](size_t s, const void* data) {
    sink.patch(entries[s].offset, static_cast<const uint8_t*>(data), sections[s].size);
    entries[s].crc32 = crc32(data, size_t(sections[s].size));
  };
  patch_section(kTree, tree.pairs.data());
  patch_section(kRecords, records.data());

  FileHeader h{};
  std::memcpy(h.magic, kMagic, sizeof kMagic);
  h.version_major = kVersionMajor;
  h.version_minor = 5;
  h.header_size = sizeof(FileHeader);
  h.feature_flags = kFeatureInstances;
  h.section_count = uint32_t(sections.size());
  h.section_table_offset = sizeof(FileHeader);
  for (int a = 0; a < 3; ++a) {
    h.scene_min[a] = scene.lo[a];
    h.scene_max[a] = scene.hi[a];
  }
  h.triangle_count = triangles;
  h.primitive_count = instances.size();
  h.node_pair_count = uint32_t(tree.pairs.size());
  h.leaf_count = uint32_t(instances.size());
  h.max_leaf_primitives = 1;
  h.tree_depth = tree.depth;
  h.file_size = file_size;
  h.header_crc = header_checksum(h, entries.data(), uint32_t(entries.size()));
  std::memcpy(head.data(), &h, sizeof h);
  std::memcpy(head.data() + sizeof h, entries.data(), entries.size() * sizeof(SectionEntry));
  sink.patch(0, head.data(), sizeof h + entries.size() * sizeof(SectionEntry));
  return written;
}

std::vector<uint8_t> link_scene_bytes(const std::vector<std::vector<uint8_t>>& objects,
                                      const std::vector<LinkInstance>& instances, const LinkOptions& options) {
  std::vector<LinkObject> sources;
  for (size_t k = 0; k < objects.size(); ++k) {
    const std::vector<uint8_t>& bytes = objects[k];
    sources.push_back(LinkObject{"object " + std::to_string(k), bytes.size(),
                                 [&bytes](uint64_t at, uint64_t n, uint8_t* out) { std::memcpy(out, bytes.data() + at, n); },
                                 bytes.data()});
  }
  std::vector<uint8_t> out;
  LinkSink sink{[&](const uint8_t* data, uint64_t n) { out.insert(out.end(), data, data + n); },
                [&](uint64_t at, const uint8_t* data, uint64_t n) { std::memcpy(out.data() + at, data, n); },
                [&](uint64_t n) { out.reserve(size_t(n)); }};
  link_scene(sources, instances, options, sink);
  return out;
}

LinkObject object_file(const std::string& path) {
  std::ifstream in(path, std::ios::binary | std::ios::ate);
  if (!in) throw LinkError(path + ": cannot open");
  const auto size = static_cast<uint64_t>(in.tellg());
  return LinkObject{path, size, [path](uint64_t at, uint64_t n, uint8_t* out) {
                      std::ifstream f(path, std::ios::binary);
                      f.seekg(std::streamoff(at));
                      f.read(reinterpret_cast<char*>(out), std::streamsize(n));
                      if (!f) throw LinkError(path + ": read failed (changed while linking?)");
                    }};
}

SceneDescription read_scene_description(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw LinkError(path + ": cannot open");
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(in);
  } catch (const nlohmann::json::exception& e) {
    throw LinkError(path + ": not valid JSON: " + e.what());
  }
  auto fail = [&](const std::string& what) { return LinkError(path + ": " + what); };
  if (!j.is_object() || !j.contains("objects") || !j["objects"].is_array() || !j.contains("instances") ||
      !j["instances"].is_array())
    throw fail("expected an object with arrays \"objects\" and \"instances\"");
  std::string folder;
  const size_t slash = path.find_last_of('/');
  if (slash != std::string::npos) folder = path.substr(0, slash + 1);
  SceneDescription d;
  for (const auto& o : j["objects"]) {
    if (!o.is_string()) throw fail("each of \"objects\" is a file name");
    const std::string p = o.get<std::string>();
    d.object_paths.push_back(!p.empty() && p[0] == '/' ? p : folder + p);
    d.object_names.push_back(p);
  }
  for (size_t i = 0; i < j["instances"].size(); ++i) {
    const auto& e = j["instances"][i];
    const std::string where = "instance " + std::to_string(i);
    if (!e.is_object() || !e.contains("object") || !e["object"].is_number_unsigned())
      throw fail(where + ": expected {\"object\": index, ...}");
    LinkInstance inst;
    const uint64_t object = e["object"].get<uint64_t>();
    if (object >= d.object_paths.size())
      throw fail(where + " names object " + std::to_string(object) + " of " + std::to_string(d.object_paths.size()));
    inst.object = uint32_t(object);
    inst.user_id = uint32_t(i);
    if (e.contains("id")) {
      if (!e["id"].is_number_unsigned() || e["id"].get<uint64_t>() > 0xFFFFFFFFull)
        throw fail(where + ": \"id\" is not an unsigned 32-bit integer");
      inst.user_id = uint32_t(e["id"].get<uint64_t>());
    }
    if (e.contains("transform")) {
      std::vector<double> flat;
      const auto& t = e["transform"];
      auto number = [&](const nlohmann::json& x) {
        if (!x.is_number()) throw fail(where + ": \"transform\" holds a value that is not a number");
        flat.push_back(x.get<double>());
      };
      if (!t.is_array()) throw fail(where + ": \"transform\" is not an array");
      for (const auto& row : t) {
        if (row.is_array())
          for (const auto& x : row) number(x);
        else
          number(row);
      }
      const bool rows = t.size() > 0 && t[0].is_array();
      if (rows && !(t.size() == 3 || t.size() == 4)) throw fail(where + ": \"transform\" needs 3 or 4 rows");
      if (rows)
        for (const auto& row : t)
          if (!row.is_array() || row.size() != 4) throw fail(where + ": each row of \"transform\" has 4 numbers");
      if (!(flat.size() == 12 || flat.size() == 16)) throw fail(where + ": \"transform\" needs 12 or 16 numbers");
      if (flat.size() == 16 && !(flat[12] == 0 && flat[13] == 0 && flat[14] == 0 && flat[15] == 1))
        throw fail(where + ": \"transform\" has a last row other than 0 0 0 1 (a projection)");
      for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 4; ++c) inst.to_world[r][c] = flat[size_t(4 * r + c)];
    }
    d.instances.push_back(inst);
  }
  return d;
}

}  // namespace qbvh16::compiler
