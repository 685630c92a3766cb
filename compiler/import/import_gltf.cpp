// import_gltf.cpp - glTF 2.0 (.gltf with external or embedded buffers, and .glb) into one mesh.
//
// The pipeline:
//  1. GLB: validate the container ourselves (tinygltf says only "Invalid glTF binary.") and
//     split it into its JSON and BIN chunks.
//  2. Parse the JSON with nlohmann to check extensionsRequired before anything else, and to
//     drop `indices` from Draco-compressed primitives: tinygltf 2.7 insists that an indices
//     accessor has a bufferView, which a Draco primitive's accessor legitimately lacks. We never
//     read that accessor (the Draco stream carries the connectivity), so removing the reference
//     changes nothing else.
//  3. Hand the (re-serialized) document to tinygltf, which loads buffers (files, data URIs,
//     the BIN chunk) and gives us typed structures.
//  4. Walk the scene graph, applying node transforms in double precision, and emit triangles.
//     Plain primitives are read through read_accessor() (gltf_accessor.cpp), Draco ones through
//     decode_draco_mesh() (import_draco.cpp); both validate every range they touch.

#include "tinygltf_config.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <map>
#include <optional>
#include <nlohmann/json.hpp>

#include "external_resource.h"
#include "gltf_accessor.h"
#include "import_internal.h"

namespace qbvh16::compiler::detail {
namespace {

constexpr uint32_t kGlbMagic = 0x46546C67;  // "glTF"
constexpr uint32_t kChunkJson = 0x4E4F534A;  // "JSON"
constexpr uint32_t kChunkBin = 0x004E4942;   // "BIN\0"

constexpr const char* kDraco = "KHR_draco_mesh_compression";

uint32_t read_u32(const char* p) {
  uint32_t v;
  std::memcpy(&v, p, 4);  // little-endian host
  return v;
}

struct GlbChunks {
  std::string json;
  std::vector<char> bin;
  bool has_bin = false;
};

// Validates the GLB header and chunk table (glTF 2.0, section 4.4) and returns the chunks.
GlbChunks split_glb(const std::string& path, const std::vector<char>& bytes) {
  const size_t size = bytes.size();
  if (size < 12) fail(path, "truncated GLB: " + std::to_string(size) + " bytes, the header needs 12");
  if (read_u32(bytes.data()) != kGlbMagic) fail(path, "not a GLB file (bad magic, expected 'glTF')");
  const uint32_t version = read_u32(bytes.data() + 4);
  if (version == 1) fail(path, "glTF 1.0 is not supported (a GLB of version 1; only glTF 2.0)");
  if (version != 2) fail(path, "GLB version " + std::to_string(version) + " is not supported (only 2)");
  const uint32_t length = read_u32(bytes.data() + 8);
  if (length != size) {
    fail(path, "GLB length field says " + std::to_string(length) + " bytes but the file has " +
                   std::to_string(size) + (length > size ? " (truncated)" : ""));
  }
  GlbChunks chunks;
  size_t offset = 12;
  for (int index = 0; offset < size; ++index) {
    if (size - offset < 8) fail(path, "truncated GLB: chunk " + std::to_string(index) + " header");
    const uint32_t chunk_length = read_u32(bytes.data() + offset);
    const uint32_t chunk_type = read_u32(bytes.data() + offset + 4);
    offset += 8;
    if (chunk_length > size - offset) {
      fail(path, "truncated GLB: chunk " + std::to_string(index) + " says " +
                     std::to_string(chunk_length) + " bytes but only " +
                     std::to_string(size - offset) + " remain");
    }
    const char* data = bytes.data() + offset;
    if (index == 0) {
      if (chunk_type != kChunkJson) fail(path, "GLB: the first chunk is not JSON");
      chunks.json.assign(data, chunk_length);
    } else if (index == 1 && chunk_type == kChunkBin) {
      chunks.bin.assign(data, data + chunk_length);
      chunks.has_bin = true;
    }  // other chunks are extensions' business; glTF says to ignore unknown ones
    offset += chunk_length;
  }
  if (chunks.json.empty()) fail(path, "GLB: no JSON chunk");
  return chunks;
}

// Extensions that change no geometry: they may be required without us understanding them.
bool is_geometry_neutral(const std::string& ext) {
  return ext.rfind("KHR_materials_", 0) == 0 || ext.rfind("KHR_texture_", 0) == 0 ||
         ext == "EXT_texture_webp" || ext == "KHR_lights_punctual";
}

void check_required_extensions(const std::string& path, const nlohmann::json& doc) {
  auto it = doc.find("extensionsRequired");
  if (it == doc.end()) return;
  if (!it->is_array()) fail(path, "extensionsRequired is not an array");
  for (const auto& e : *it) {
    if (!e.is_string()) fail(path, "extensionsRequired holds a non-string");
    const std::string ext = e.get<std::string>();
    if (ext == kDraco || ext == "KHR_mesh_quantization" || is_geometry_neutral(ext)) continue;
    fail(path, "required extension " + ext +
                   " is not supported (supported: KHR_draco_mesh_compression, "
                   "KHR_mesh_quantization, and shading-only KHR_materials_*/KHR_texture_*)");
  }
}

void strip_draco_indices(nlohmann::json& doc) {
  auto meshes = doc.find("meshes");
  if (meshes == doc.end() || !meshes->is_array()) return;
  for (auto& mesh : *meshes) {
    if (!mesh.is_object() || !mesh.contains("primitives") || !mesh["primitives"].is_array()) continue;
    for (auto& primitive : mesh["primitives"]) {
      if (!primitive.is_object()) continue;
      auto ext = primitive.find("extensions");
      if (ext != primitive.end() && ext->is_object() && ext->contains(kDraco)) {
        primitive.erase("indices");
      }
    }
  }
}

// glTF 1.0 used objects keyed by name where 2.0 has arrays, and says so in asset.version.
void check_gltf_version(const std::string& path, const nlohmann::json& doc) {
  bool version_1 = false;
  auto asset = doc.find("asset");
  if (asset != doc.end() && asset->is_object()) {
    auto version = asset->find("version");
    if (version != asset->end() && version->is_string()) {
      const std::string v = version->get<std::string>();
      version_1 = v == "1" || v.rfind("1.", 0) == 0;
    }
  }
  for (const char* key : {"buffers", "bufferViews", "accessors", "meshes", "nodes"}) {
    auto it = doc.find(key);
    version_1 = version_1 || (it != doc.end() && it->is_object());
  }
  if (version_1) fail(path, "glTF 1.0 is not supported (only glTF 2.0)");
}

uint64_t json_length(const std::string& path, const nlohmann::json& object, const char* key,
                     const std::string& what) {
  auto it = object.find(key);
  if (it == object.end()) return 0;
  if (!it->is_number_unsigned()) fail(path, what + ": " + key + " is not a non-negative integer");
  return it->get<uint64_t>();
}

// The one place buffers are loaded. tinygltf would open any path a buffer URI names, so it is
// never given one: every buffer is read here through the ResourcePolicy (external_resource.h),
// placed at a 16-byte aligned offset in one BIN chunk, and the document is rewritten to point
// its bufferViews into that chunk. tinygltf then loads a GLB from memory and opens no file.
// Each bufferView is checked against its own buffer first, so that merging cannot let one read
// another buffer's bytes.
std::vector<unsigned char> build_glb(const std::string& path, nlohmann::json& doc, const GlbChunks& chunks,
                                     const ResourcePolicy& policy) {
  struct Placed {
    std::string uri;  // empty: the GLB's own BIN chunk
    uint64_t length = 0, offset = 0;
  };
  std::vector<Placed> placed;
  uint64_t bin_size = 0;
  auto buffers = doc.find("buffers");
  if (buffers != doc.end()) {
    if (!buffers->is_array()) fail(path, "buffers is not an array");
    for (size_t i = 0; i < buffers->size(); ++i) {
      const nlohmann::json& buffer = (*buffers)[i];
      const std::string what = "buffer " + std::to_string(i);
      if (!buffer.is_object()) fail(path, what + " is not an object");
      Placed p;
      p.length = json_length(path, buffer, "byteLength", what);
      auto uri = buffer.find("uri");
      if (uri != buffer.end()) {
        if (!uri->is_string()) fail(path, what + ": uri is not a string");
        p.uri = uri->get<std::string>();
        policy.check(p.uri, p.length, what);
      } else if (i == 0 && chunks.has_bin) {
        if (p.length > chunks.bin.size()) {
          fail(path, what + " declares " + std::to_string(p.length) + " bytes but the GLB's BIN chunk has " +
                         std::to_string(chunks.bin.size()));
        }
      } else {
        fail(path, what + " has no uri" + (i == 0 ? " and the file has no BIN chunk" : ""));
      }
      p.offset = (bin_size + 15) / 16 * 16;
      bin_size = p.offset + p.length;
      placed.push_back(p);
    }
  }

  auto views = doc.find("bufferViews");
  if (views != doc.end()) {
    if (!views->is_array()) fail(path, "bufferViews is not an array");
    for (size_t v = 0; v < views->size(); ++v) {
      nlohmann::json& view = (*views)[v];
      const std::string what = "bufferView " + std::to_string(v);
      if (!view.is_object()) fail(path, what + " is not an object");
      auto b = view.find("buffer");
      if (b == view.end() || !b->is_number_unsigned() || b->get<uint64_t>() >= placed.size()) {
        fail(path, what + " names no existing buffer (the file has " + std::to_string(placed.size()) + ")");
      }
      const Placed& p = placed[b->get<size_t>()];
      const uint64_t offset = json_length(path, view, "byteOffset", what);
      const uint64_t length = json_length(path, view, "byteLength", what);
      if (offset > p.length || length > p.length - offset) {
        fail(path, what + " (offset " + std::to_string(offset) + ", " + std::to_string(length) +
                       " bytes) is out of range of buffer " + b->dump() + " (" + std::to_string(p.length) +
                       " bytes)");
      }
      view["buffer"] = 0;
      view["byteOffset"] = p.offset + offset;
    }
  }
  if (!placed.empty()) doc["buffers"] = nlohmann::json::array({{{"byteLength", bin_size}}});

  std::string json = doc.dump();
  while (json.size() % 4) json.push_back(' ');
  const uint64_t padded_bin = (bin_size + 3) / 4 * 4;
  const uint64_t total = 12 + 8 + json.size() + (placed.empty() ? 0 : 8 + padded_bin);
  if (total > 0xFFFFFFFFull) {  // the GLB container holds 32-bit lengths
    fail(path, "the buffers hold " + std::to_string(bin_size) + " bytes, more than this importer supports (4 GiB)");
  }
  std::vector<unsigned char> out(static_cast<size_t>(total), 0);
  unsigned char* w = out.data();
  auto put_u32 = [&w](uint64_t v) {
    const uint32_t u = static_cast<uint32_t>(v);
    std::memcpy(w, &u, 4);
    w += 4;
  };
  put_u32(kGlbMagic);
  put_u32(2);
  put_u32(total);
  put_u32(json.size());
  put_u32(kChunkJson);
  std::memcpy(w, json.data(), json.size());
  w += json.size();
  if (!placed.empty()) {
    put_u32(padded_bin);
    put_u32(kChunkBin);
    for (size_t i = 0; i < placed.size(); ++i) {
      const Placed& p = placed[i];
      if (p.uri.empty()) {
        std::memcpy(w + p.offset, chunks.bin.data(), static_cast<size_t>(p.length));
      } else {
        policy.read_into(p.uri, p.length, "buffer " + std::to_string(i), w + p.offset);
      }
    }
  }
  return out;
}

// tinygltf's file-system callbacks, for the case that some path of it still tries to open a
// file: it gets nothing (build_glb has already loaded every buffer).
bool no_file_exists(const std::string&, void*) { return false; }
std::string no_expand(const std::string& path, void*) { return path; }
bool no_read(std::vector<unsigned char>*, std::string* err, const std::string& path, void*) {
  if (err) *err += "refused to open '" + path + "': buffers are loaded by the importer only\n";
  return false;
}
bool no_write(std::string* err, const std::string&, const std::vector<unsigned char>&, void*) {
  if (err) *err += "writing is not allowed\n";
  return false;
}

std::string trim(std::string s) {
  while (!s.empty() && (s.back() == '\n' || s.back() == '\r' || s.back() == ' ')) s.pop_back();
  return s;
}

// Images are irrelevant to geometry: accept them unseen.
bool ignore_image(tinygltf::Image*, const int, std::string*, std::string*, int, int,
                  const unsigned char*, int, void*) {
  return true;
}

tinygltf::Model load_model(const std::string& path, const ImportOptions& options) {
  const std::vector<char> bytes = read_file_bytes(path);
  const bool binary = bytes.size() >= 4 && read_u32(bytes.data()) == kGlbMagic;
  const bool glb_extension = path.size() >= 4 &&
                             (path.compare(path.size() - 4, 4, ".glb") == 0 ||
                              path.compare(path.size() - 4, 4, ".GLB") == 0);
  GlbChunks chunks;
  if (binary || glb_extension) {
    chunks = split_glb(path, bytes);
  } else {
    chunks.json.assign(bytes.begin(), bytes.end());
  }

  nlohmann::json doc;
  try {
    doc = nlohmann::json::parse(chunks.json);
  } catch (const nlohmann::json::exception& e) {
    fail(path, std::string("invalid glTF JSON: ") + e.what());
  }
  if (!doc.is_object()) fail(path, "invalid glTF JSON: the document is not an object");
  check_gltf_version(path, doc);
  check_required_extensions(path, doc);
  strip_draco_indices(doc);
  const ResourcePolicy policy(path, options.resource_roots);
  const std::vector<unsigned char> glb = build_glb(path, doc, chunks, policy);

  tinygltf::TinyGLTF loader;
  loader.SetImageLoader(ignore_image, nullptr);
  loader.SetFsCallbacks(tinygltf::FsCallbacks{no_file_exists, no_expand, no_read, no_write, nullptr});
  tinygltf::Model model;
  std::string err, warn;
  const bool ok = loader.LoadBinaryFromMemory(&model, &err, &warn, glb.data(),
                                              static_cast<unsigned int>(glb.size()), "");
  if (!ok) fail(path, "glTF could not be loaded: " + trim(err.empty() ? warn : err));
  return model;
}

// Column-major 4x4, as glTF stores node matrices.
using Mat4 = std::array<double, 16>;

constexpr Mat4 kIdentity = {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1};

Mat4 multiply(const Mat4& a, const Mat4& b) {
  Mat4 r{};
  for (int col = 0; col < 4; ++col) {
    for (int row = 0; row < 4; ++row) {
      double s = 0.0;
      for (int k = 0; k < 4; ++k) s += a[k * 4 + row] * b[col * 4 + k];
      r[col * 4 + row] = s;
    }
  }
  return r;
}

Mat4 local_transform(const tinygltf::Node& node, const std::string& path, int index) {
  const std::string what = "node " + std::to_string(index) + ": ";
  if (!node.matrix.empty()) {
    if (node.matrix.size() != 16) fail(path, what + "matrix does not have 16 numbers");
    Mat4 m;
    std::copy(node.matrix.begin(), node.matrix.end(), m.begin());
    return m;
  }
  // M = T * R * S (glTF 2.0, 5.25).
  double t[3] = {0, 0, 0}, s[3] = {1, 1, 1}, q[4] = {0, 0, 0, 1};
  if (!node.translation.empty()) {
    if (node.translation.size() != 3) fail(path, what + "translation does not have 3 numbers");
    std::copy(node.translation.begin(), node.translation.end(), t);
  }
  if (!node.scale.empty()) {
    if (node.scale.size() != 3) fail(path, what + "scale does not have 3 numbers");
    std::copy(node.scale.begin(), node.scale.end(), s);
  }
  if (!node.rotation.empty()) {
    if (node.rotation.size() != 4) fail(path, what + "rotation does not have 4 numbers");
    std::copy(node.rotation.begin(), node.rotation.end(), q);
  }
  const double x = q[0], y = q[1], z = q[2], w = q[3];
  // Rotation matrix of a unit quaternion, columns first.
  const double r[9] = {1 - 2 * (y * y + z * z), 2 * (x * y + z * w),     2 * (x * z - y * w),
                       2 * (x * y - z * w),     1 - 2 * (x * x + z * z), 2 * (y * z + x * w),
                       2 * (x * z + y * w),     2 * (y * z - x * w),     1 - 2 * (x * x + y * y)};
  Mat4 m{};
  for (int col = 0; col < 3; ++col) {
    for (int row = 0; row < 3; ++row) m[col * 4 + row] = r[col * 3 + row] * s[col];
  }
  m[12] = t[0];
  m[13] = t[1];
  m[14] = t[2];
  m[15] = 1.0;
  return m;
}

double determinant3(const Mat4& m) {
  return m[0] * (m[5] * m[10] - m[9] * m[6]) - m[4] * (m[1] * m[10] - m[9] * m[2]) +
         m[8] * (m[1] * m[6] - m[5] * m[2]);
}

// Flattens the scene graph into one SourceMesh. Material ids are numbered in order of first
// use in `material_ids`, which several flatteners may share (one per instanced mesh).
class SceneFlattener {
 public:
  SceneFlattener(const tinygltf::Model& model, const std::string& path, std::map<int, uint32_t>& material_ids)
      : model_(model), path_(path), material_ids_(material_ids) {}

  // The nodes that draw meshes, in pre-order from node `index`: each one's mesh and its world
  // transform.
  void collect_draws(int index, const Mat4& parent, int depth, std::vector<std::pair<int, Mat4>>& draws) const {
    if (index < 0 || static_cast<size_t>(index) >= model_.nodes.size()) {
      fail(path_, "node " + std::to_string(index) + " does not exist (the file has " +
                      std::to_string(model_.nodes.size()) + ")");
    }
    // A valid glTF node hierarchy is a forest, so its depth is below the node count; deeper
    // means a cycle, which would otherwise recurse forever.
    if (static_cast<size_t>(depth) > model_.nodes.size()) {
      fail(path_, "node " + std::to_string(index) + " is its own ancestor (cyclic hierarchy)");
    }
    const tinygltf::Node& node = model_.nodes[static_cast<size_t>(index)];
    const Mat4 world = multiply(parent, local_transform(node, path_, index));
    if (node.mesh >= 0) {
      if (static_cast<size_t>(node.mesh) >= model_.meshes.size()) {
        fail(path_, "mesh " + std::to_string(node.mesh) + " does not exist (the file has " +
                        std::to_string(model_.meshes.size()) + ")");
      }
      draws.emplace_back(node.mesh, world);
    }
    for (int child : node.children) collect_draws(child, world, depth + 1, draws);
  }

  // Every mesh a node (and its descendants) draws, with its world transform, in drawing order.
  void add_node(int index, const Mat4& parent, int depth) {
    std::vector<std::pair<int, Mat4>> draws;
    collect_draws(index, parent, depth, draws);
    for (const auto& [mesh, world] : draws) add_mesh(mesh, world);
  }

  void add_mesh(int index, const Mat4& world) {
    if (static_cast<size_t>(index) >= model_.meshes.size()) {
      fail(path_, "mesh " + std::to_string(index) + " does not exist (the file has " +
                      std::to_string(model_.meshes.size()) + ")");
    }
    const tinygltf::Mesh& mesh = model_.meshes[static_cast<size_t>(index)];
    for (size_t p = 0; p < mesh.primitives.size(); ++p) {
      add_primitive(mesh.primitives[p],
                    "mesh " + std::to_string(index) + " primitive " + std::to_string(p) + ": ",
                    world);
    }
  }

  SourceMesh take() {
    out_.material_count = std::max<uint32_t>(1, static_cast<uint32_t>(material_ids_.size()));
    return std::move(out_);
  }
  // The mesh as made so far, without setting its material count (instanced meshes take the
  // whole file's count once every mesh is read).
  SourceMesh take_part() { return std::move(out_); }

 private:
  void add_primitive(const tinygltf::Primitive& primitive, const std::string& what,
                     const Mat4& world) {
    const int mode = primitive.mode;
    if (mode == TINYGLTF_MODE_POINTS || mode == TINYGLTF_MODE_LINE ||
        mode == TINYGLTF_MODE_LINE_LOOP || mode == TINYGLTF_MODE_LINE_STRIP) {
      return;  // no surface to trace
    }
    if (mode != TINYGLTF_MODE_TRIANGLES && mode != TINYGLTF_MODE_TRIANGLE_STRIP &&
        mode != TINYGLTF_MODE_TRIANGLE_FAN) {
      fail(path_, what + "unknown primitive mode " + std::to_string(mode));
    }
    auto position = primitive.attributes.find("POSITION");
    if (position == primitive.attributes.end()) fail(path_, what + "no POSITION attribute");

    std::vector<std::array<double, 3>> local;
    std::vector<std::array<uint32_t, 3>> triangles;
    auto draco = primitive.extensions.find(kDraco);
    if (draco != primitive.extensions.end()) {
      read_draco(draco->second, position->second, what, local, triangles);
    } else {
      read_plain(primitive, mode, position->second, what, local, triangles);
    }
    if (triangles.empty()) return;

    const uint32_t material = material_id(primitive.material, what);
    const bool flip = determinant3(world) < 0.0;  // glTF: negative scale flips the winding
    const uint32_t base = static_cast<uint32_t>(out_.positions.size());
    if (out_.positions.size() + local.size() > std::numeric_limits<uint32_t>::max()) {
      fail(path_, "too many vertices for 32-bit indices");
    }
    for (const auto& p : local) {
      std::array<double, 3> q;
      for (int row = 0; row < 3; ++row) {
        q[row] = world[row] * p[0] + world[4 + row] * p[1] + world[8 + row] * p[2] + world[12 + row];
      }
      out_.positions.push_back(q);
    }
    for (const auto& t : triangles) {
      if (flip) {
        out_.triangles.push_back({base + t[0], base + t[2], base + t[1]});
      } else {
        out_.triangles.push_back({base + t[0], base + t[1], base + t[2]});
      }
      out_.triangle_material.push_back(material);
    }
  }

  void read_plain(const tinygltf::Primitive& primitive, int mode, int position_accessor,
                  const std::string& what, std::vector<std::array<double, 3>>& local,
                  std::vector<std::array<uint32_t, 3>>& triangles) {
    const AccessorRequirement position_req{
        3,
        {TINYGLTF_COMPONENT_TYPE_FLOAT, TINYGLTF_COMPONENT_TYPE_BYTE,
         TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE, TINYGLTF_COMPONENT_TYPE_SHORT,
         TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT},
        true};
    const std::vector<double> xyz =
        read_accessor(model_, position_accessor, position_req, path_, what + "POSITION ");
    const size_t count = xyz.size() / 3;
    local.resize(count);
    for (size_t i = 0; i < count; ++i) local[i] = {xyz[3 * i], xyz[3 * i + 1], xyz[3 * i + 2]};

    std::vector<uint32_t> indices;
    if (primitive.indices >= 0) {
      const AccessorRequirement index_req{
          1,
          {TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE, TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT,
           TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT},
          false};
      const std::vector<double> raw =
          read_accessor(model_, primitive.indices, index_req, path_, what + "indices ");
      indices.resize(raw.size());
      for (size_t i = 0; i < raw.size(); ++i) {
        if (raw[i] >= static_cast<double>(count)) {
          fail(path_, what + "index " + std::to_string(static_cast<uint64_t>(raw[i])) +
                          " at position " + std::to_string(i) + " is out of range (" +
                          std::to_string(count) + " vertices)");
        }
        indices[i] = static_cast<uint32_t>(raw[i]);
      }
    } else {
      indices.resize(count);
      for (size_t i = 0; i < count; ++i) indices[i] = static_cast<uint32_t>(i);
    }

    const size_t n = indices.size();
    if (mode == TINYGLTF_MODE_TRIANGLES) {
      for (size_t i = 0; i + 2 < n; i += 3) {
        triangles.push_back({indices[i], indices[i + 1], indices[i + 2]});
      }
    } else if (mode == TINYGLTF_MODE_TRIANGLE_STRIP) {
      // Every other strip triangle swaps its first two corners to keep a consistent winding.
      for (size_t i = 0; i + 2 < n; ++i) {
        if (i % 2 == 0) {
          triangles.push_back({indices[i], indices[i + 1], indices[i + 2]});
        } else {
          triangles.push_back({indices[i + 1], indices[i], indices[i + 2]});
        }
      }
    } else {
      for (size_t i = 1; i + 1 < n; ++i) {
        triangles.push_back({indices[0], indices[i], indices[i + 1]});
      }
    }
  }

  void read_draco(const tinygltf::Value& ext, int position_accessor, const std::string& what_in,
                  std::vector<std::array<double, 3>>& local,
                  std::vector<std::array<uint32_t, 3>>& triangles) {
    const std::string what = what_in + kDraco + ": ";
    if (!ext.IsObject()) fail(path_, what + "the extension is not an object");
    const tinygltf::Value& view_value = ext.Get("bufferView");
    const tinygltf::Value& attributes = ext.Get("attributes");
    if (!view_value.IsNumber()) fail(path_, what + "no bufferView");
    if (!attributes.IsObject() || !attributes.Get("POSITION").IsNumber()) {
      fail(path_, what + "attributes do not name POSITION");
    }
    const int view_index = view_value.GetNumberAsInt();
    const int unique_id = attributes.Get("POSITION").GetNumberAsInt();
    if (unique_id < 0) fail(path_, what + "negative POSITION attribute id");
    if (view_index < 0 || static_cast<size_t>(view_index) >= model_.bufferViews.size()) {
      fail(path_, what + "bufferView " + std::to_string(view_index) + " does not exist");
    }
    const tinygltf::BufferView& view = model_.bufferViews[static_cast<size_t>(view_index)];
    if (view.buffer < 0 || static_cast<size_t>(view.buffer) >= model_.buffers.size()) {
      fail(path_, what + "bufferView " + std::to_string(view_index) + " names a missing buffer");
    }
    const auto& data = model_.buffers[static_cast<size_t>(view.buffer)].data;
    if (view.byteOffset > data.size() || view.byteLength > data.size() - view.byteOffset) {
      fail(path_, what + "bufferView " + std::to_string(view_index) +
                      " is out of range of its buffer (" + std::to_string(data.size()) + " bytes)");
    }
    // The accessor describes the decoded data; its normalized flag governs integer positions.
    if (position_accessor < 0 || static_cast<size_t>(position_accessor) >= model_.accessors.size()) {
      fail(path_, what + "POSITION accessor " + std::to_string(position_accessor) +
                      " does not exist");
    }
    const bool normalized = model_.accessors[static_cast<size_t>(position_accessor)].normalized;
    DracoGeometry geometry = decode_draco_mesh(
        reinterpret_cast<const char*>(data.data() + view.byteOffset), view.byteLength, path_,
        what, unique_id, normalized);
    local = std::move(geometry.positions);
    triangles = std::move(geometry.triangles);
  }

  uint32_t material_id(int material, const std::string& what) {
    if (material >= 0 && static_cast<size_t>(material) >= model_.materials.size()) {
      fail(path_, what + "material " + std::to_string(material) + " does not exist (the file has " +
                      std::to_string(model_.materials.size()) + ")");
    }
    // Ids in order of first use; "no material" (-1) is a material like any other.
    auto [it, inserted] = material_ids_.emplace(material, static_cast<uint32_t>(material_ids_.size()));
    (void)inserted;
    return it->second;
  }

  const tinygltf::Model& model_;
  const std::string& path_;
  SourceMesh out_;
  std::map<int, uint32_t>& material_ids_;
};

// The scenes to draw: the default scene if there is one, else every scene (a file without
// `scene` leaves the choice to us and dropping geometry is the worse surprise); empty when the
// file has no scenes at all (a mesh library).
std::vector<int> scenes_to_draw(const tinygltf::Model& model, const std::string& path) {
  std::vector<int> scenes;
  if (model.defaultScene >= 0) {
    if (static_cast<size_t>(model.defaultScene) >= model.scenes.size()) {
      fail(path, "default scene " + std::to_string(model.defaultScene) + " does not exist");
    }
    scenes.push_back(model.defaultScene);
  } else {
    for (size_t s = 0; s < model.scenes.size(); ++s) scenes.push_back(static_cast<int>(s));
  }
  return scenes;
}

}  // namespace

SourceMesh import_gltf(const std::string& path, const ImportOptions& options) {
  const tinygltf::Model model = load_model(path, options);
  std::map<int, uint32_t> material_ids;
  SceneFlattener flattener(model, path, material_ids);
  if (model.defaultScene >= 0 || !model.scenes.empty()) {
    for (int s : scenes_to_draw(model, path)) {
      for (int root : model.scenes[static_cast<size_t>(s)].nodes) flattener.add_node(root, kIdentity, 0);
    }
  } else {
    // No scenes at all: the file is a mesh library; take every mesh untransformed.
    for (size_t m = 0; m < model.meshes.size(); ++m) flattener.add_mesh(static_cast<int>(m), kIdentity);
  }
  return flattener.take();
}

std::optional<SourceScene> import_gltf_instances(const std::string& path, const ImportOptions& options) {
  const tinygltf::Model model = load_model(path, options);
  std::map<int, uint32_t> material_ids;
  SceneFlattener walker(model, path, material_ids);
  std::vector<std::pair<int, Mat4>> draws;
  if (model.defaultScene >= 0 || !model.scenes.empty())
    for (int s : scenes_to_draw(model, path))
      for (int root : model.scenes[static_cast<size_t>(s)].nodes) walker.collect_draws(root, kIdentity, 0, draws);
  std::map<int, int> uses;
  bool reused = false;
  for (const auto& [mesh, world] : draws) reused = reused || ++uses[mesh] > 1;
  if (!reused) return std::nullopt;
  // Each drawn mesh once, in its own space, in order of first draw (so that material ids are
  // numbered as a flattened import numbers them); each draw an instance of it.
  SourceScene scene;
  std::map<int, uint32_t> object_of;
  for (const auto& [mesh, world] : draws) {
    auto [it, inserted] = object_of.emplace(mesh, static_cast<uint32_t>(scene.meshes.size()));
    if (inserted) {
      SceneFlattener one(model, path, material_ids);
      one.add_mesh(mesh, kIdentity);
      scene.meshes.push_back(one.take_part());
      scene.mesh_names.push_back("mesh " + std::to_string(mesh));
    }
    MeshInstance instance;
    instance.mesh = it->second;
    for (int row = 0; row < 3; ++row)
      for (int col = 0; col < 4; ++col) instance.to_world[size_t(4 * row + col)] = world[size_t(4 * col + row)];
    scene.instances.push_back(instance);
  }
  const uint32_t materials = std::max<uint32_t>(1, static_cast<uint32_t>(material_ids.size()));
  for (SourceMesh& m : scene.meshes) m.material_count = materials;
  return scene;
}

}  // namespace qbvh16::compiler::detail
