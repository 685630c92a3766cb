// import_writers.h - writes a reference triangle mesh in every format import_mesh reads, for
// import_test.cpp. The writers are deliberately plain (text via printf-style formatting, binary
// via explicit little-endian records, glTF JSON by hand) so a test failure points at the
// importer, not at a clever writer.
#pragma once

#include <array>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <string>
#include <vector>

namespace import_test {

struct RefMesh {
  std::vector<std::array<float, 3>> positions;
  std::vector<std::array<uint32_t, 3>> triangles;
};

inline void write_bytes(const std::string& path, const std::vector<char>& bytes) {
  std::ofstream out(path, std::ios::binary);
  out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  if (!out) throw std::runtime_error("cannot write " + path);
}

inline void write_text(const std::string& path, const std::string& text) {
  write_bytes(path, std::vector<char>(text.begin(), text.end()));
}

template <typename T>
void append(std::vector<char>& out, const T& v) {
  const char* p = reinterpret_cast<const char*>(&v);
  out.insert(out.end(), p, p + sizeof v);
}

// %.9g round-trips every float exactly through strtof.
inline std::string fmt3(const std::array<float, 3>& p) {
  char buf[96];
  std::snprintf(buf, sizeof buf, "%.9g %.9g %.9g", p[0], p[1], p[2]);
  return buf;
}

inline void write_obj(const std::string& path, const RefMesh& m) {
  std::string s = "# written by import_test\n";
  for (const auto& p : m.positions) s += "v " + fmt3(p) + "\n";
  for (const auto& t : m.triangles) {
    s += "f " + std::to_string(t[0] + 1) + " " + std::to_string(t[1] + 1) + " " +
         std::to_string(t[2] + 1) + "\n";
  }
  write_text(path, s);
}

inline void write_off(const std::string& path, const RefMesh& m) {
  std::string s = "OFF\n" + std::to_string(m.positions.size()) + " " +
                  std::to_string(m.triangles.size()) + " 0\n";
  for (const auto& p : m.positions) s += fmt3(p) + "\n";
  for (const auto& t : m.triangles) {
    s += "3 " + std::to_string(t[0]) + " " + std::to_string(t[1]) + " " + std::to_string(t[2]) + "\n";
  }
  write_text(path, s);
}

inline void write_ply(const std::string& path, const RefMesh& m, bool binary) {
  std::string header = std::string("ply\nformat ") +
                       (binary ? "binary_little_endian" : "ascii") + " 1.0\nelement vertex " +
                       std::to_string(m.positions.size()) +
                       "\nproperty float x\nproperty float y\nproperty float z\nelement face " +
                       std::to_string(m.triangles.size()) +
                       "\nproperty list uchar int vertex_indices\nend_header\n";
  std::vector<char> out(header.begin(), header.end());
  if (binary) {
    for (const auto& p : m.positions) append(out, p);
    for (const auto& t : m.triangles) {
      append(out, uint8_t{3});
      for (uint32_t v : t) append(out, static_cast<int32_t>(v));
    }
  } else {
    std::string body;
    for (const auto& p : m.positions) body += fmt3(p) + "\n";
    for (const auto& t : m.triangles) {
      body += "3 " + std::to_string(t[0]) + " " + std::to_string(t[1]) + " " + std::to_string(t[2]) + "\n";
    }
    out.insert(out.end(), body.begin(), body.end());
  }
  write_bytes(path, out);
}

inline void write_stl(const std::string& path, const RefMesh& m, bool binary) {
  if (binary) {
    std::vector<char> out(80, ' ');
    append(out, static_cast<uint32_t>(m.triangles.size()));
    for (const auto& t : m.triangles) {
      append(out, std::array<float, 3>{0, 0, 0});  // normal: readers must not need it
      for (uint32_t v : t) append(out, m.positions[v]);
      append(out, uint16_t{0});
    }
    write_bytes(path, out);
  } else {
    std::string s = "solid ref\n";
    for (const auto& t : m.triangles) {
      s += "facet normal 0 0 0\nouter loop\n";
      for (uint32_t v : t) s += "vertex " + fmt3(m.positions[v]) + "\n";
      s += "endloop\nendfacet\n";
    }
    s += "endsolid ref\n";
    write_text(path, s);
  }
}

// A glTF document plus its one binary buffer, written as .gltf + external .bin or as .glb.
struct Gltf {
  nlohmann::json doc;
  std::vector<char> bin;
};

inline void pad4(std::vector<char>& v, char fill) {
  while (v.size() % 4) v.push_back(fill);
}

// Appends bytes to the buffer as a new bufferView (4-byte aligned) and returns its index.
inline int add_view(Gltf& g, const std::vector<char>& bytes, int stride = 0) {
  pad4(g.bin, 0);
  nlohmann::json view = {{"buffer", 0}, {"byteOffset", g.bin.size()}, {"byteLength", bytes.size()}};
  if (stride) view["byteStride"] = stride;
  g.bin.insert(g.bin.end(), bytes.begin(), bytes.end());
  g.doc["bufferViews"].push_back(view);
  return static_cast<int>(g.doc["bufferViews"].size() - 1);
}

inline int add_accessor(Gltf& g, nlohmann::json accessor) {
  g.doc["accessors"].push_back(std::move(accessor));
  return static_cast<int>(g.doc["accessors"].size() - 1);
}

inline Gltf new_gltf() {
  Gltf g;
  g.doc = {{"asset", {{"version", "2.0"}, {"generator", "import_test"}}},
           {"bufferViews", nlohmann::json::array()},
           {"accessors", nlohmann::json::array()}};
  return g;
}

// bin_name: the external buffer's file name (in the same folder), for .gltf.
inline void write_gltf(const std::string& path, Gltf g, const std::string& bin_name) {
  pad4(g.bin, 0);
  g.doc["buffers"] = {{{"byteLength", g.bin.size()}, {"uri", bin_name}}};
  const std::string folder = path.substr(0, path.find_last_of('/') + 1);
  write_bytes(folder + bin_name, g.bin);
  write_text(path, g.doc.dump(1));
}

inline std::vector<char> glb_bytes(Gltf g) {
  pad4(g.bin, 0);
  g.doc["buffers"] = {{{"byteLength", g.bin.size()}}};
  std::string json = g.doc.dump();
  while (json.size() % 4) json.push_back(' ');
  std::vector<char> out;
  const uint32_t total = static_cast<uint32_t>(12 + 8 + json.size() + 8 + g.bin.size());
  append(out, uint32_t{0x46546C67});
  append(out, uint32_t{2});
  append(out, total);
  append(out, static_cast<uint32_t>(json.size()));
  append(out, uint32_t{0x4E4F534A});
  out.insert(out.end(), json.begin(), json.end());
  append(out, static_cast<uint32_t>(g.bin.size()));
  append(out, uint32_t{0x004E4942});
  out.insert(out.end(), g.bin.begin(), g.bin.end());
  return out;
}

}  // namespace import_test
