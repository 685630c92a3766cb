// mesh_file_checks.cpp - what OpenMesh's readers silently get wrong, checked on the raw bytes.
//
// OpenMesh reads numbers with iostreams: "nan", "inf" or an overflowing "1e999" make the stream
// fail, after which the reader drops the vertex or passes on garbage indices. A file cut short
// just yields fewer faces. So before OpenMesh sees a file we look for non-finite numbers in the
// text formats and remember the counts the file declares; import_openmesh.cpp compares them
// with what was read.

#include <algorithm>
#include <cctype>
#include <cmath>
#include <limits>
#include <cstdlib>
#include <cstring>
#include <sstream>

#include "import_internal.h"

namespace qbvh16::compiler::detail {
namespace {

// Splits the file into lines and lines into whitespace-separated tokens.
class TextScanner {
 public:
  explicit TextScanner(const std::vector<char>& bytes) : bytes_(bytes) {}

  // Advances to the next line; false at the end.
  bool next_line() {
    if (pos_ >= bytes_.size()) return false;
    const size_t start = pos_;
    while (pos_ < bytes_.size() && bytes_[pos_] != '\n') ++pos_;
    line_.assign(bytes_.data() + start, pos_ - start);
    if (pos_ < bytes_.size()) ++pos_;
    ++line_number_;
    tokens_.clear();
    size_t i = 0;
    while (i < line_.size()) {
      while (i < line_.size() && std::isspace(static_cast<unsigned char>(line_[i]))) ++i;
      const size_t begin = i;
      while (i < line_.size() && !std::isspace(static_cast<unsigned char>(line_[i]))) ++i;
      if (i > begin) tokens_.push_back(line_.substr(begin, i - begin));
    }
    return true;
  }
  const std::vector<std::string>& tokens() const { return tokens_; }
  size_t line_number() const { return line_number_; }

 private:
  const std::vector<char>& bytes_;
  size_t pos_ = 0;
  size_t line_number_ = 0;
  std::string line_;
  std::vector<std::string> tokens_;
};

// Fails if a token is a number that does not fit a finite double (nan, inf, 1e999).
void check_finite_tokens(const std::string& path, const TextScanner& scanner, size_t first) {
  const auto& tokens = scanner.tokens();
  for (size_t i = first; i < tokens.size(); ++i) {
    const char* s = tokens[i].c_str();
    char* end = nullptr;
    const double v = std::strtod(s, &end);
    if (end != s && *end == '\0' && !std::isfinite(v)) {
      fail(path, "line " + std::to_string(scanner.line_number()) + ": non-finite coordinate '" +
                     tokens[i] + "'");
    }
    // OpenMesh parses float and silently drops a vertex it cannot hold; no ray could reach it.
    if (end != s && *end == '\0' && std::fabs(v) > std::numeric_limits<float>::max()) {
      fail(path, "line " + std::to_string(scanner.line_number()) + ": coordinate '" + tokens[i] +
                     "' is beyond the float range (3.4e38)");
    }
  }
}

bool to_count(const std::string& token, size_t& out) {
  char* end = nullptr;
  const unsigned long long v = std::strtoull(token.c_str(), &end, 10);
  if (end == token.c_str() || *end != '\0' || token[0] == '-') return false;
  out = static_cast<size_t>(v);
  return true;
}

// Three numbers from tokens[first..], parsed as double; false unless all three parse whole.
bool parse_point(const std::vector<std::string>& tokens, size_t first, std::array<double, 3>& out) {
  if (tokens.size() < first + 3) return false;
  for (int a = 0; a < 3; ++a) {
    const char* s = tokens[first + a].c_str();
    char* end = nullptr;
    out[a] = std::strtod(s, &end);
    if (end == s || *end != '\0') return false;
  }
  return true;
}

// What OpenMesh's OFF reader takes from the first line ([ST][C][N]OFF[ BINARY]), decided the
// way its can_u_read() does, so that we check the layout it will actually read.
struct OffLayout {
  bool texcoord = false, color = false, normal = false, binary = false;
};

OffLayout off_layout(const std::vector<char>& bytes) {
  OffLayout layout;
  size_t n = 0;
  while (n < bytes.size() && bytes[n] != '\n') ++n;
  const std::string line(bytes.data(), n);
  size_t p = 0;
  if (line.compare(p, 2, "ST") == 0) layout.texcoord = true, p += 2;
  if (line.compare(p, 1, "C") == 0) layout.color = true, p += 1;
  if (line.compare(p, 1, "N") == 0) layout.normal = true, p += 1;
  layout.binary = line.size() >= p + 10 && line.compare(p + 4, 6, "BINARY") == 0;
  return layout;
}

// OpenMesh reads a face's vertex count and then that many indices, without looking at the
// stream's state: a count that fails to parse leaves the previous one, a count of 4e9 (or "-1")
// appends that many handles, out of memory. So we walk the faces as it does, with the same
// std::istream operations, and fail on a malformed number or a count the rest of the file
// cannot hold.
void check_off_ascii_faces(const std::string& path, const std::vector<char>& bytes,
                           const OffLayout& layout) {
  std::istringstream in(std::string(bytes.begin(), bytes.end()));
  std::string line;
  std::getline(in, line);
  unsigned int nv = 0, nf = 0, ne = 0;
  in >> nv >> nf >> ne;
  if (!in) fail(path, "malformed OFF header: the counts are not numbers");
  float x;
  for (unsigned int i = 0; i < nv && !in.eof(); ++i) {
    for (int c = 0; c < (layout.normal ? 6 : 3); ++c) in >> x;
    if (!in) fail(path, "malformed OFF: vertex " + std::to_string(i) +
                                " is not 3 numbers in float range");
    std::getline(in, line);  // colours and texture coordinates come from the rest of the line
  }
  for (unsigned int f = 0; f < nf; ++f) {
    unsigned int n = 0, index = 0;
    in >> n;
    if (!in) fail(path, "malformed OFF: face " + std::to_string(f) + " has no vertex count");
    // Each index takes at least two characters (" 0").
    const std::streamoff at = in.tellg();  // -1 at the end of the file
    const size_t rest = at < 0 ? 0 : bytes.size() - std::min(bytes.size(), static_cast<size_t>(at));
    if (n > rest / 2) {
      fail(path, "malformed OFF: face " + std::to_string(f) + " declares " + std::to_string(n) +
                     " vertices, more than the rest of the file holds");
    }
    for (unsigned int i = 0; i < n; ++i) in >> index;
    if (!in) fail(path, "malformed OFF: face " + std::to_string(f) + " has a malformed vertex index");
    if (layout.color) std::getline(in, line);
  }
}

// Binary OFF: 32-bit counts and values after the first line. OpenMesh's loops stop only at the
// declared counts, so everything they will read must lie inside the file.
void check_off_binary(const std::string& path, const std::vector<char>& bytes,
                      const OffLayout& layout) {
  size_t pos = 0;
  while (pos < bytes.size() && bytes[pos] != '\n') ++pos;
  ++pos;
  auto word = [&](const char* what) {
    if (pos > bytes.size() || bytes.size() - pos < 4) fail(path, std::string("truncated binary OFF: ") + what);
    uint32_t v;
    std::memcpy(&v, bytes.data() + pos, 4);
    pos += 4;
    return v;
  };
  const uint32_t nv = word("header");
  const uint32_t nf = word("header");
  word("header");
  const uint64_t vertex_words = 3 + (layout.normal ? 3 : 0) + (layout.color ? 3 : 0) +
                                (layout.texcoord ? 2 : 0);
  const uint64_t vertex_bytes = 4 * vertex_words * nv;
  if (pos > bytes.size() || vertex_bytes > bytes.size() - pos) {
    fail(path, "truncated binary OFF: " + std::to_string(nv) + " vertices do not fit in the file");
  }
  pos += static_cast<size_t>(vertex_bytes);
  for (uint32_t f = 0; f < nf; ++f) {
    const uint32_t n = word("faces");
    if (n > (bytes.size() - pos) / 4) {
      fail(path, "truncated binary OFF: face " + std::to_string(f) + " declares " +
                     std::to_string(n) + " vertices, more than the file holds");
    }
    pos += 4 * static_cast<size_t>(n);
  }
}

DeclaredCounts check_off(const std::string& path, const std::vector<char>& bytes) {
  TextScanner scanner(bytes);
  DeclaredCounts counts;
  // Header: a keyword ending in "OFF" (OFF, COFF, NOFF, STOFF...), then "V F E", possibly on the
  // same line; '#' starts a comment.
  std::vector<std::string> header;
  bool binary = false;
  bool keyword_seen = false;
  size_t numbers = 0;  // body numbers, counted for the truncation check below
  while (header.size() < 3 && scanner.next_line()) {
    for (const std::string& tok : scanner.tokens()) {
      if (tok[0] == '#') break;
      if (!keyword_seen) {
        keyword_seen = true;
        if (tok.size() < 3 || tok.compare(tok.size() - 3, 3, "OFF") != 0) {
          fail(path, "not an OFF file: it does not start with an OFF keyword");
        }
        continue;
      }
      if (tok == "BINARY") {
        binary = true;
        continue;
      }
      if (header.size() < 3) {
        header.push_back(tok);
      } else {
        ++numbers;  // body data sharing the header's last line
      }
    }
    if (binary) break;
  }
  // Binary or not as OpenMesh decides it ("OFF BINARY" with exactly one space).
  const OffLayout layout = off_layout(bytes);
  if (layout.binary) {
    check_off_binary(path, bytes, layout);
    return {};  // binary OFF: the counts are binary too
  }
  if (binary) fail(path, "malformed OFF header: BINARY must follow the keyword after one space");
  size_t v = 0, f = 0;
  if (header.size() < 2 || !to_count(header[0], v) || !to_count(header[1], f)) {
    fail(path, "truncated or malformed OFF header (expected vertex and face counts)");
  }
  counts.vertices = v;
  counts.faces = f;
  // A body cut short is invisible to OpenMesh, which repeats the last values it managed to
  // read. Writers put one element per line, so fewer than V + F data lines means truncation;
  // for odd layouts we also accept the layout-free bound of 3 numbers per vertex and 4 per
  // triangle face ("3 a b c").
  size_t data_lines = 0;
  bool exact = numbers == 0;  // one vertex per line, from the line after the header
  while (scanner.next_line()) {
    check_finite_tokens(path, scanner, 0);
    bool has_data = false;
    for (const std::string& tok : scanner.tokens()) {
      if (tok[0] == '#') break;
      ++numbers;
      has_data = true;
    }
    if (has_data && data_lines < v) {
      std::array<double, 3> p;
      exact = exact && parse_point(scanner.tokens(), 0, p);
      if (exact) counts.exact_positions.push_back(p);
    }
    if (has_data) ++data_lines;
  }
  if (!exact) counts.exact_positions.clear();
  if (data_lines < static_cast<uint64_t>(v) + f &&
      numbers < 3 * static_cast<uint64_t>(v) + 4 * static_cast<uint64_t>(f)) {
    fail(path, "truncated OFF: the header declares " + std::to_string(v) + " vertices and " +
                   std::to_string(f) + " faces but the file holds only " +
                   std::to_string(numbers) + " numbers");
  }
  check_off_ascii_faces(path, bytes, layout);
  return counts;
}

// ---- PLY ------------------------------------------------------------------------------------
// OpenMesh's PLY reader parses the header with operator>> and loops until it reads
// "end_header", checking only bad(): a count that is not a number, or the end of the file,
// leaves the stream failed and the loop spinning forever. A property before any element calls
// back() on an empty vector. Its body loops trust the element counts and every face's list
// length (an int list of 4e9 entries, or a garbage one after a failed read, is an allocation
// bomb). So we parse the header token by token as it does, and walk the body with the layout it
// will read, before OpenMesh sees the file.

struct PlyProperty {
  size_t size = 0;        // bytes of the value type in binary files; 0 if unknown
  bool list = false;
  size_t count_size = 0;  // bytes of a list's count
  bool is_float = false;  // float32/float (OpenMesh reads other colour types as int)
  std::string name;
};

struct PlyElement {
  std::string name;
  uint64_t count = 0;
  std::vector<PlyProperty> properties;
};

size_t ply_type_size(const std::string& t) {
  if (t == "int8" || t == "uint8" || t == "char" || t == "uchar") return 1;
  if (t == "int16" || t == "uint16" || t == "short" || t == "ushort") return 2;
  if (t == "int32" || t == "uint32" || t == "int" || t == "uint" || t == "float32" || t == "float")
    return 4;
  if (t == "float64" || t == "double") return 8;
  return 0;
}

// Whitespace-separated tokens of a byte range, as operator>> on a std::string sees them.
class ByteTokens {
 public:
  ByteTokens(const std::vector<char>& bytes, size_t pos) : b_(bytes), pos_(pos) {}
  std::string next() {
    while (pos_ < b_.size() && std::isspace(static_cast<unsigned char>(b_[pos_]))) ++pos_;
    const size_t start = pos_;
    while (pos_ < b_.size() && !std::isspace(static_cast<unsigned char>(b_[pos_]))) ++pos_;
    return std::string(b_.data() + start, pos_ - start);
  }
  void skip_line() {
    while (pos_ < b_.size() && b_[pos_] != '\n') ++pos_;
    if (pos_ < b_.size()) ++pos_;
  }
  size_t pos() const { return pos_; }

 private:
  const std::vector<char>& b_;
  size_t pos_;
};

bool is_vertex_indices(const PlyElement& e, const PlyProperty& p) {
  return e.name == "face" && p.list && (p.name == "vertex_index" || p.name == "vertex_indices");
}

bool is_vertex_float(const std::string& name) {
  return name == "x" || name == "y" || name == "z" || name == "nx" || name == "ny" ||
         name == "nz" || name == "u" || name == "s" || name == "v" || name == "t";
}

bool is_colour(const std::string& name, bool vertex) {
  return name == "red" || name == "green" || name == "blue" || name == "alpha" ||
         (vertex && (name == "diffuse_red" || name == "diffuse_green" || name == "diffuse_blue"));
}

// ASCII body: the same std::istream reads OpenMesh's read_ascii makes, failing where it would
// go on with a failed stream.
void check_ply_ascii_body(const std::string& path, const std::vector<char>& bytes, size_t body,
                          const std::vector<PlyElement>& elements, uint64_t face_count) {
  std::istringstream in(std::string(bytes.begin(), bytes.end()));
  in.seekg(static_cast<std::streamoff>(body));
  std::string trash;
  float f;
  int c;
  for (const PlyElement& e : elements) {
    if (in.eof()) return;  // OpenMesh stops here; the count check reports it
    const bool vertex = e.name == "vertex", face = e.name == "face";
    const uint64_t count = face ? face_count : e.count;
    for (uint64_t i = 0; i < count && !in.eof(); ++i) {
      for (const PlyProperty& p : e.properties) {
        if (face && is_vertex_indices(e, p)) {
          unsigned int n = 0, index = 0;
          in >> n;
          const std::streamoff at = in.tellg();  // -1 at the end of the file
          const size_t rest = at < 0 ? 0 : bytes.size() - std::min(bytes.size(), static_cast<size_t>(at));
          if (in && n > rest / 2) {
            fail(path, "malformed PLY: face " + std::to_string(i) + " declares " +
                           std::to_string(n) + " vertices, more than the rest of the file holds");
          }
          for (unsigned int k = 0; in && k < n; ++k) in >> index;
        } else if (!p.list && vertex && is_vertex_float(p.name)) {
          in >> f;
        } else if (!p.list && (vertex || face) && is_colour(p.name, vertex)) {
          if (p.is_float) in >> f; else in >> c;
        } else {
          in >> trash;
        }
      }
      if (in.fail()) {
        fail(path, "malformed PLY: " + e.name + " " + std::to_string(i) +
                       " does not hold the numbers its header declares");
      }
    }
    if (face) return;  // OpenMesh reads nothing after the faces
  }
}

// Binary body: every face list must lie inside the file (OpenMesh reads past the end into
// uninitialised counts otherwise).
void check_ply_binary_body(const std::string& path, const std::vector<char>& bytes, size_t pos,
                           const std::vector<PlyElement>& elements, bool big_endian) {
  auto need = [&](size_t n, const std::string& what) {
    if (pos > bytes.size() || n > bytes.size() - pos) fail(path, "truncated binary PLY: " + what);
  };
  for (const PlyElement& e : elements) {
    for (uint64_t i = 0; i < e.count; ++i) {
      const std::string what = e.name + " " + std::to_string(i);
      for (const PlyProperty& p : e.properties) {
        if (!is_vertex_indices(e, p)) {
          // OpenMesh consumes one value of the type for a scalar or an unread list.
          need(p.size, what);
          pos += p.size;
          continue;
        }
        if (p.size == 0) fail(path, "PLY: the vertex_indices list has an unsupported value type");
        need(p.count_size, what);
        uint32_t n = 0;
        unsigned char raw[4] = {0, 0, 0, 0};
        std::memcpy(raw, bytes.data() + pos, p.count_size);
        if (big_endian) std::reverse(raw, raw + p.count_size);
        std::memcpy(&n, raw, 4);  // little-endian host, as everywhere in this project
        pos += p.count_size;
        if (n > (bytes.size() - pos) / p.size) {
          fail(path, "truncated binary PLY: face " + std::to_string(i) + " declares " +
                         std::to_string(n) + " vertices, more than the file holds");
        }
        pos += n * p.size;
      }
    }
    if (e.name == "face") return;
  }
}

DeclaredCounts check_ply(const std::string& path, const std::vector<char>& bytes) {
  DeclaredCounts counts;
  {
    TextScanner scanner(bytes);
    if (!scanner.next_line() || scanner.tokens().empty() || scanner.tokens()[0] != "ply") {
      fail(path, "not a PLY file: it does not start with 'ply'");
    }
  }
  size_t first_line = 0;
  while (first_line < bytes.size() && bytes[first_line] != '\n') ++first_line;
  ByteTokens tokens(bytes, first_line + 1);
  tokens.next();  // "format", not checked by OpenMesh either
  const std::string format = tokens.next();
  const std::string version = tokens.next();
  {
    // operator>> into a float fails on "nan", "inf" or "1e99", and then OpenMesh never finds
    // end_header; plain decimals only.
    char* end = nullptr;
    const float v = std::strtof(version.c_str(), &end);
    if (version.empty() || *end != '\0' || !std::isfinite(v) ||
        version.find_first_not_of("0123456789.+-eE") != std::string::npos) {
      fail(path, "malformed PLY header: format version '" + version + "'");
    }
  }
  const bool ascii = format == "ascii";
  if (!ascii && format != "binary_little_endian" && format != "binary_big_endian") {
    fail(path, "unsupported PLY format '" + format + "'");
  }
  std::vector<PlyElement> elements;
  size_t stream_pos = tokens.pos();  // where OpenMesh's header loop last stood, see below
  for (std::string keyword = tokens.next(); keyword != "end_header"; keyword = tokens.next()) {
    if (keyword.empty()) fail(path, "truncated PLY header (no end_header)");
    if (keyword == "comment") {
      tokens.skip_line();
    } else if (keyword == "element") {
      PlyElement e;
      e.name = tokens.next();
      const std::string n = tokens.next();
      if (!to_count(n, e.count) || e.count > 0xFFFFFFFFull) {
        fail(path, "malformed PLY element count '" + n + "'");
      }
      if (e.name == "vertex") counts.vertices = e.count;
      if (e.name == "face") counts.faces = e.count;
      elements.push_back(e);
    } else if (keyword == "property") {
      if (elements.empty()) fail(path, "malformed PLY header: a property before any element");
      PlyProperty p;
      const std::string a = tokens.next();
      if (a == "list") {
        const std::string index_type = tokens.next();
        const std::string value_type = tokens.next();
        p.name = tokens.next();
        p.list = true;
        if (index_type != "uint8" && index_type != "uchar" && index_type != "uint16" && index_type != "int") {
          fail(path, "PLY: unsupported list count type '" + index_type + "'");
        }
        p.count_size = ply_type_size(index_type);
        p.size = ply_type_size(value_type);
      } else {
        // "property TYPE NAME", or NAME TYPE: OpenMesh takes whichever is a type.
        const std::string b = tokens.next();
        const bool a_is_type = ply_type_size(a) != 0;
        const std::string& type = a_is_type ? a : b;
        p.name = a_is_type ? b : ply_type_size(b) != 0 ? a : "Unsupported";
        p.size = ply_type_size(type);
        p.is_float = type == "float32" || type == "float";
      }
      elements.back().properties.push_back(p);
    }
    stream_pos = tokens.pos();
  }
  const size_t after_header = tokens.pos();
  // Binary data: OpenMesh seeks back to stream_pos and skips "\nend_header\n" (12 bytes, 14
  // with CRLF) from there.
  size_t body = after_header;
  if (!ascii) {
    const bool crlf = stream_pos + 1 < bytes.size() && bytes[stream_pos] == '\r' && bytes[stream_pos + 1] == '\n';
    body = stream_pos + (crlf ? 14 : 12);
  }
  const size_t body_size = body < bytes.size() ? bytes.size() - body : 0;
  uint64_t face_count = 0;
  for (const PlyElement& e : elements) {
    // No instance takes fewer bytes than this, so no count may exceed the body's size / it.
    uint64_t least = 0;
    for (const PlyProperty& p : e.properties) least += ascii ? 1 : (p.list ? p.count_size : p.size);
    if (e.count > body_size / std::max<uint64_t>(1, least)) {
      fail(path, "truncated PLY: element " + e.name + " declares " + std::to_string(e.count) +
                     " entries, more than the file holds");
    }
    if (e.name == "face") face_count = e.count;
  }
  if (ascii) {
    TextScanner scanner(bytes);
    bool ended = false;
    while (!ended && scanner.next_line()) {
      ended = !scanner.tokens().empty() && scanner.tokens()[0] == "end_header";
    }
    while (scanner.next_line()) check_finite_tokens(path, scanner, 0);
    check_ply_ascii_body(path, bytes, after_header, elements, face_count);
  } else {
    check_ply_binary_body(path, bytes, body, elements, format == "binary_big_endian");
  }
  return counts;
}

}  // namespace

StlKind classify_stl(const std::string& path, const std::vector<char>& bytes) {
  // Binary STL: 80-byte header, uint32 triangle count, 50 bytes per triangle. The size test
  // comes first because some binary files start their header with "solid" too.
  if (bytes.size() >= 84) {
    uint32_t n;
    std::memcpy(&n, bytes.data() + 80, 4);
    if (84 + 50 * static_cast<uint64_t>(n) == bytes.size()) return StlKind::kBinary;
  }
  const bool starts_solid = bytes.size() >= 5 && std::memcmp(bytes.data(), "solid", 5) == 0;
  if (!starts_solid) {
    if (bytes.size() < 84) {
      fail(path, "truncated STL: " + std::to_string(bytes.size()) +
                     " bytes, too short for a binary header and not ASCII");
    }
    uint32_t n;
    std::memcpy(&n, bytes.data() + 80, 4);
    fail(path, "truncated binary STL: the header says " + std::to_string(n) + " triangles (" +
                   std::to_string(84 + 50 * static_cast<uint64_t>(n)) +
                   " bytes) but the file has " + std::to_string(bytes.size()));
  }
  TextScanner scanner(bytes);
  bool end_seen = false;
  while (scanner.next_line()) {
    const auto& t = scanner.tokens();
    if (t.empty()) continue;
    if (t[0] == "vertex") check_finite_tokens(path, scanner, 1);
    if (t[0] == "endsolid") end_seen = true;
  }
  if (!end_seen) fail(path, "truncated ASCII STL (no 'endsolid')");
  return StlKind::kAscii;
}

DeclaredCounts check_mesh_file(const std::string& path, const std::string& ext,
                               const std::vector<char>& bytes) {
  if (ext == "off") return check_off(path, bytes);
  if (ext == "ply") return check_ply(path, bytes);
  return {};
}

}  // namespace qbvh16::compiler::detail
