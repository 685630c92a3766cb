// draco_header.cpp - check_draco_declared_counts(): read a Draco stream's header far enough to
// know what decoding it would allocate, and refuse a compression bomb before Draco allocates.
//
// Draco's decoder (1.5.5, Debian's) sizes its corner table and vertex arrays from the counts a
// stream declares, before it has read the data that would have to back them: a 78-byte
// edgebreaker stream declaring 10^8 faces made it allocate 3.8 GB (found by the importer
// fuzzer). No real mesh compresses that far. The most compressible one we could make, a perfect
// 1000 x 1000 grid, takes 50,720 bytes for 2M faces and 1M vertices (39 faces a byte,
// draco_encoder -cl 10); so a stream may declare at most kMaxPerByte faces, and as many
// vertices, per byte of its own size (6.5 times that grid's density), plus a small allowance.
//
// The layout read here follows Draco's bitstream specification and its decoder's backwards
// compatibility paths: header, metadata (version >= 1.3, when flagged), then the connectivity
// header of the sequential or the edgebreaker method, whose counts are fixed 32-bit before
// version 2.0 (sequential: before 2.2) and LEB128 varints after.

#include <cstdint>
#include <string>

#include "import_internal.h"

namespace qbvh16::compiler::detail {
namespace {

constexpr uint64_t kMaxPerByte = 256;
constexpr uint64_t kAllowance = 4096;  // tiny streams of tiny meshes
constexpr int kMaxMetadataDepth = 32;  // the decoder recurses; so do we, boundedly

// Reads the stream front to back; every read reports whether the bytes were there.
class DracoReader {
 public:
  DracoReader(const unsigned char* data, size_t size) : data_(data), size_(size) {}

  bool u8(uint32_t& v) {
    if (pos_ >= size_) return false;
    v = data_[pos_++];
    return true;
  }
  bool u16(uint32_t& v) {
    uint32_t lo, hi;
    if (!u8(lo) || !u8(hi)) return false;
    v = lo | hi << 8;
    return true;
  }
  bool u32(uint32_t& v) {
    uint32_t lo, hi;
    if (!u16(lo) || !u16(hi)) return false;
    v = lo | hi << 16;
    return true;
  }
  bool varint(uint32_t& v) {  // LEB128, at most 5 bytes for 32 bits
    v = 0;
    for (int shift = 0; shift < 35; shift += 7) {
      uint32_t byte;
      if (!u8(byte)) return false;
      if (shift == 28 && byte > 0x0F) return false;
      v |= (byte & 0x7F) << shift;
      if (!(byte & 0x80)) return true;
    }
    return false;
  }
  bool skip(uint32_t n) {
    if (n > size_ - pos_) return false;
    pos_ += n;
    return true;
  }
  // One metadata record and its sub-records (Draco spec 4.4-4.6).
  bool metadata(int depth) {
    if (depth > kMaxMetadataDepth) return false;
    uint32_t entries, size;
    if (!varint(entries)) return false;
    for (uint32_t i = 0; i < entries; ++i) {
      if (!u8(size) || !skip(size) || !u8(size) || !skip(size)) return false;
    }
    uint32_t children;
    if (!varint(children)) return false;
    for (uint32_t i = 0; i < children; ++i) {
      if (!u8(size) || !skip(size) || !metadata(depth + 1)) return false;
    }
    return true;
  }

 private:
  const unsigned char* data_;
  size_t size_;
  size_t pos_ = 0;
};

struct DracoCounts {
  uint64_t faces = 0, vertices = 0;
};

// False where the stream ends or is malformed before the counts: Draco will then refuse it too.
bool read_counts(const unsigned char* data, size_t size, DracoCounts& out) {
  DracoReader r(data, size);
  uint32_t major, minor, type, method, flags;
  if (!r.skip(5) || !r.u8(major) || !r.u8(minor) || !r.u8(type) || !r.u8(method) || !r.u16(flags)) return false;
  const uint32_t version = major << 8 | minor;
  if (type != 1) return false;  // not a triangular mesh: refused before decoding anyway
  if (version >= 0x0103 && (flags & 0x8000)) {
    uint32_t records, id;
    if (!r.varint(records)) return false;
    for (uint32_t i = 0; i < records; ++i) {
      if (!r.varint(id) || !r.metadata(0)) return false;
    }
    if (!r.metadata(0)) return false;
  }
  auto count = [&](bool fixed, uint32_t& v) { return fixed ? r.u32(v) : r.varint(v); };
  if (method == 0) {  // sequential
    uint32_t faces, points;
    if (!count(version < 0x0202, faces) || !count(version < 0x0202, points)) return false;
    out = {faces, points};
    return true;
  }
  if (method == 1) {  // edgebreaker
    uint32_t traversal, new_vertices, vertices, faces, attribute_data, symbols, split_symbols;
    if (!r.u8(traversal)) return false;
    if (version < 0x0202 && !count(version < 0x0200, new_vertices)) return false;
    if (!count(version < 0x0200, vertices) || !count(version < 0x0200, faces) || !r.u8(attribute_data) ||
        !count(version < 0x0200, symbols) || !count(version < 0x0200, split_symbols))
      return false;
    out = {faces, uint64_t(vertices) + split_symbols};
    return true;
  }
  return false;
}

}  // namespace

void check_draco_declared_counts(const char* data, size_t size, const std::string& path, const std::string& where) {
  DracoCounts counts;
  if (!read_counts(reinterpret_cast<const unsigned char*>(data), size, counts)) return;
  const uint64_t limit = kMaxPerByte * uint64_t(size) + kAllowance;
  if (counts.faces > limit || counts.vertices > limit) {
    fail(path, where + "the Draco stream declares " + std::to_string(counts.faces) + " faces and " +
                   std::to_string(counts.vertices) + " vertices in " + std::to_string(size) +
                   " bytes, more than " + std::to_string(kMaxPerByte) +
                   " a byte: refused as a compression bomb before decoding");
  }
}

}  // namespace qbvh16::compiler::detail
