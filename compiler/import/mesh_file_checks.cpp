// mesh_file_checks.cpp - what OpenMesh's readers silently get wrong, checked on the raw bytes.
//
// OpenMesh reads numbers with iostreams: "nan", "inf" or an overflowing "1e999" make the stream
// fail, after which the reader drops the vertex or passes on garbage indices. A file cut short
// just yields fewer faces. So before OpenMesh sees a file we look for non-finite numbers in the
// text formats and remember the counts the file declares; import_openmesh.cpp compares them
// with what was read.

#include <cctype>
#include <cmath>
#include <cstdlib>
#include <cstring>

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

DeclaredCounts check_obj(const std::string& path, const std::vector<char>& bytes) {
  TextScanner scanner(bytes);
  DeclaredCounts counts;
  bool exact = true;
  while (scanner.next_line()) {
    const auto& t = scanner.tokens();
    if (t.empty() || t[0] != "v") continue;
    check_finite_tokens(path, scanner, 1);
    std::array<double, 3> p;
    exact = exact && parse_point(t, 1, p);
    if (exact) counts.exact_positions.push_back(p);
  }
  if (!exact) counts.exact_positions.clear();
  return counts;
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
    if (binary) return {};  // binary OFF: counts are binary too; leave it to OpenMesh
  }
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
  return counts;
}

DeclaredCounts check_ply(const std::string& path, const std::vector<char>& bytes) {
  TextScanner scanner(bytes);
  DeclaredCounts counts;
  bool ascii = false, ended = false;
  if (!scanner.next_line() || scanner.tokens().empty() || scanner.tokens()[0] != "ply") {
    fail(path, "not a PLY file: it does not start with 'ply'");
  }
  while (!ended && scanner.next_line()) {
    const auto& t = scanner.tokens();
    if (t.empty()) continue;
    if (t[0] == "format" && t.size() >= 2) ascii = t[1] == "ascii";
    if (t[0] == "element" && t.size() >= 3) {
      size_t n = 0;
      if (!to_count(t[2], n)) fail(path, "malformed PLY element count '" + t[2] + "'");
      if (t[1] == "vertex") counts.vertices = n;
      if (t[1] == "face") counts.faces = n;
    }
    if (t[0] == "end_header") ended = true;
  }
  if (!ended) fail(path, "truncated PLY header (no end_header)");
  if (ascii) {
    while (scanner.next_line()) check_finite_tokens(path, scanner, 0);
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
  if (ext == "obj") return check_obj(path, bytes);
  if (ext == "off") return check_off(path, bytes);
  if (ext == "ply") return check_ply(path, bytes);
  return {};
}

}  // namespace qbvh16::compiler::detail
