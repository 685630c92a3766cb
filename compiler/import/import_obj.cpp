// import_obj.cpp - Wavefront OBJ: vertex positions, polygonal faces and `usemtl` groups.
//
// OBJ is read here rather than through OpenMesh's reader, which the compiler used before,
// because that reader cannot give what a scene compiler needs:
//  * it resolves `usemtl` into colours from the `.mtl` file, never into group ids, so every OBJ
//    was one material (quad pairing must not join two materials, and hits report them);
//  * it opens the file that `mtllib` names, relative to the OBJ (an asset could make it open a
//    FIFO and hang, or read a file outside its folder); here `mtllib` is never opened;
//  * it drops faces that repeat a vertex, parses coordinates as float (a small part far from
//    the origin collapses) and asserts on a face element without an index.
// Only `v`, `f` and `usemtl` carry geometry for us; every other statement (vt, vn, g, o, s,
// l, p, mtllib, free-form curves) is skipped. Numbers are read with std::from_chars: exact
// double parsing, independent of the locale.

#include <algorithm>
#include <charconv>
#include <cmath>
#include <limits>
#include <map>
#include <string_view>

#include "import_internal.h"
#include "polygon_triangulation.h"

namespace qbvh16::compiler::detail {
namespace {

bool is_space(char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\f' || c == '\v'; }

// One logical line (joined over trailing-backslash continuations), split into tokens; a token
// that starts with '#' ends the line.
class ObjLines {
 public:
  explicit ObjLines(const std::vector<char>& bytes) : data_(bytes.data()), size_(bytes.size()) {}

  bool next() {
    tokens_.clear();
    if (pos_ >= size_) return false;
    line_number_ = next_line_number_;
    joined_.clear();
    bool continued = true;
    while (continued && pos_ < size_) {
      size_t end = pos_;
      while (end < size_ && data_[end] != '\n') ++end;
      size_t content_end = end;
      while (content_end > pos_ && is_space(data_[content_end - 1])) --content_end;
      continued = content_end > pos_ && data_[content_end - 1] == '\\';
      joined_.append(data_ + pos_, content_end - pos_ - (continued ? 1 : 0));
      joined_.push_back(' ');
      pos_ = end < size_ ? end + 1 : end;
      ++next_line_number_;
    }
    for (size_t i = 0; i < joined_.size();) {
      while (i < joined_.size() && is_space(joined_[i])) ++i;
      const size_t begin = i;
      while (i < joined_.size() && !is_space(joined_[i])) ++i;
      if (i == begin) continue;
      if (joined_[begin] == '#') break;
      tokens_.emplace_back(joined_.data() + begin, i - begin);
    }
    return true;
  }
  const std::vector<std::string_view>& tokens() const { return tokens_; }
  size_t line_number() const { return line_number_; }
  // The rest of the line after the keyword, e.g. a material name that holds spaces.
  std::string rest() const {
    std::string s;
    for (size_t i = 1; i < tokens_.size(); ++i) s += (i > 1 ? " " : "") + std::string(tokens_[i]);
    return s;
  }

 private:
  const char* data_;
  size_t size_;
  size_t pos_ = 0;
  size_t line_number_ = 0, next_line_number_ = 1;
  std::string joined_;
  std::vector<std::string_view> tokens_;
};

class ObjReader {
 public:
  explicit ObjReader(const std::string& path) : path_(path) {}

  SourceMesh read(const std::vector<char>& bytes) {
    ObjLines lines(bytes);
    while (lines.next()) {
      const auto& t = lines.tokens();
      if (t.empty()) continue;
      if (t[0] == "v") {
        read_vertex(lines);
      } else if (t[0] == "f" || t[0] == "fo") {
        read_face(lines);
      } else if (t[0] == "usemtl") {
        material_name_ = lines.rest();
        material_ = kNoId;
      }
    }
    return finish();
  }

 private:
  [[noreturn]] void fail_at(const ObjLines& lines, const std::string& problem) const {
    fail(path_, "line " + std::to_string(lines.line_number()) + ": " + problem);
  }

  void read_vertex(const ObjLines& lines) {
    const auto& t = lines.tokens();
    if (t.size() < 4) fail_at(lines, "a vertex with fewer than 3 coordinates (truncated file?)");
    std::array<double, 3> p;
    for (int a = 0; a < 3; ++a) {
      std::string_view s = t[1 + a];
      if (!s.empty() && s[0] == '+') s.remove_prefix(1);  // from_chars takes no '+'
      const auto [end, ec] = std::from_chars(s.data(), s.data() + s.size(), p[a]);
      if (ec == std::errc::result_out_of_range) {
        fail_at(lines, "coordinate '" + std::string(t[1 + a]) + "' is beyond the float range (3.4e38)");
      }
      if (ec != std::errc() || end != s.data() + s.size()) {
        fail_at(lines, "vertex coordinate '" + std::string(t[1 + a]) + "' is not a number");
      }
      if (!std::isfinite(p[a])) fail_at(lines, "non-finite coordinate '" + std::string(t[1 + a]) + "'");
      // The runtimes trace in float: a coordinate beyond its range could never be reached.
      if (std::fabs(p[a]) > std::numeric_limits<float>::max()) {
        fail_at(lines, "coordinate '" + std::string(t[1 + a]) + "' is beyond the float range (3.4e38)");
      }
    }
    positions_.push_back(p);
  }

  // Elements are v, v/vt, v//vn or v/vt/vn; only v matters. Negative indices count back from
  // the vertices read so far; positive ones are checked against the whole file at the end.
  void read_face(const ObjLines& lines) {
    const auto& t = lines.tokens();
    ++face_count_;
    if (material_ == kNoId) material_ = material_id(material_name_);
    Face face;
    face.line = lines.line_number();
    face.number = face_count_;
    face.material = material_;
    face.begin = vertices_.size();
    for (size_t i = 1; i < t.size(); ++i) {
      const std::string_view e = t[i];
      long long index = 0;
      const auto [end, ec] = std::from_chars(e.data(), e.data() + e.size(), index);
      if (ec != std::errc() || !(end == e.data() + e.size() || *end == '/')) {
        fail_at(lines, "face element '" + std::string(e) + "' does not start with a vertex index");
      }
      if (index < 0) {
        const long long resolved = static_cast<long long>(positions_.size()) + index;
        if (resolved < 0) {
          fail_at(lines, "face " + std::to_string(face.number) + " references vertex " + std::to_string(index) +
                             " (a negative index counts back from the " + std::to_string(positions_.size()) +
                             " vertices read so far)");
        }
        vertices_.push_back(static_cast<uint64_t>(resolved));
      } else if (index == 0) {
        fail_at(lines, "face " + std::to_string(face.number) + " references vertex 0 (OBJ counts from 1)");
      } else {
        vertices_.push_back(static_cast<uint64_t>(index - 1));
      }
    }
    face.count = vertices_.size() - face.begin;
    if (face.count < 3) {
      fail_at(lines, "face has " + std::to_string(face.count) +
                         " vertices, a face needs at least 3 (truncated file?)");
    }
    faces_.push_back(face);
  }

  // Ids in order of first use by a face; faces before any `usemtl` (or after a `usemtl` without
  // a name) form a material of their own.
  uint32_t material_id(const std::string& name) {
    auto [it, inserted] = materials_.emplace(name, static_cast<uint32_t>(materials_.size()));
    (void)inserted;
    return it->second;
  }

  SourceMesh finish() {
    SourceMesh mesh;
    mesh.positions = std::move(positions_);
    const size_t n = mesh.positions.size();
    if (n > std::numeric_limits<uint32_t>::max()) fail(path_, "too many vertices for 32-bit indices");
    std::vector<uint32_t> polygon;
    for (const Face& face : faces_) {
      polygon.clear();
      for (size_t i = face.begin; i < face.begin + face.count; ++i) {
        const uint64_t v = vertices_[i];
        if (v >= n) {
          fail(path_, "line " + std::to_string(face.line) + ": face " + std::to_string(face.number) +
                          " references vertex " + std::to_string(v + 1) + ", the file has " + std::to_string(n) +
                          " vertices");
        }
        polygon.push_back(static_cast<uint32_t>(v));
      }
      triangulate_polygon(mesh.positions, polygon, mesh.triangles);
      mesh.triangle_material.resize(mesh.triangles.size(), face.material);
    }
    mesh.material_count = std::max<uint32_t>(1, static_cast<uint32_t>(materials_.size()));
    return mesh;
  }

  struct Face {
    size_t line = 0, number = 0;  // for messages
    uint32_t material = 0;
    size_t begin = 0, count = 0;  // its vertices in vertices_
  };
  static constexpr uint32_t kNoId = std::numeric_limits<uint32_t>::max();

  const std::string& path_;
  std::vector<std::array<double, 3>> positions_;
  std::vector<Face> faces_;
  std::vector<uint64_t> vertices_;  // every face's vertex indices, 0-based, range-checked in finish()
  std::map<std::string, uint32_t> materials_;
  std::string material_name_;       // of the last `usemtl`
  uint32_t material_ = kNoId;       // its id, once a face has used it
  size_t face_count_ = 0;
};

}  // namespace

SourceMesh import_obj(const std::string& path) {
  const std::vector<char> bytes = read_file_bytes(path);
  return ObjReader(path).read(bytes);
}

}  // namespace qbvh16::compiler::detail
