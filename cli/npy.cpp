// npy.cpp - NumPy's .npy format, versions 1.0 to 3.0, for the two array types we exchange.
#include "qbvh16/npy.h"

#include <cstring>
#include <fstream>
#include <regex>

namespace qbvh16 {
namespace {

const char kMagic[] = "\x93NUMPY";
const char kHitDescr[] = "[('t', '<f4'), ('u', '<f4'), ('v', '<f4'), ('prim', '<u4')]";
const char kInstanceHitDescr[] = "[('t', '<f4'), ('u', '<f4'), ('v', '<f4'), ('prim', '<u4'), ('instance', '<u4')]";

std::vector<uint8_t> npy_bytes(const std::string& descr, const std::string& shape, const void* data, size_t size) {
  std::string dict = "{'descr': " + descr + ", 'fortran_order': False, 'shape': " + shape + ", }";
  // Version 1.0; the header is padded with spaces so that the data starts 64-byte aligned.
  const size_t unpadded = 10 + dict.size() + 1;
  dict.append((64 - unpadded % 64) % 64, ' ');
  dict.push_back('\n');
  std::vector<uint8_t> out(10 + dict.size() + size);
  std::memcpy(out.data(), kMagic, 6);
  out[6] = 1;
  out[7] = 0;
  out[8] = uint8_t(dict.size() & 0xFF);
  out[9] = uint8_t(dict.size() >> 8);
  std::memcpy(out.data() + 10, dict.data(), dict.size());
  if (size) std::memcpy(out.data() + 10 + dict.size(), data, size);
  return out;
}

struct Parsed {
  std::string descr;
  std::vector<uint64_t> shape;
  size_t data_offset;
};

Parsed parse_header(const std::vector<uint8_t>& b, const std::string& name) {
  if (b.size() < 10 || std::memcmp(b.data(), kMagic, 6) != 0) throw NpyError(name + ": not a .npy file");
  const int major = b[6];
  size_t header_len, start;
  if (major == 1) {
    header_len = b[8] | (size_t(b[9]) << 8);
    start = 10;
  } else if (major == 2 || major == 3) {
    if (b.size() < 12) throw NpyError(name + ": truncated .npy header");
    header_len = b[8] | (size_t(b[9]) << 8) | (size_t(b[10]) << 16) | (size_t(b[11]) << 24);
    start = 12;
  } else {
    throw NpyError(name + ": unsupported .npy version " + std::to_string(major));
  }
  if (header_len > b.size() - start) throw NpyError(name + ": truncated .npy header");
  const std::string h(reinterpret_cast<const char*>(b.data() + start), header_len);
  Parsed p;
  std::smatch m;
  if (std::regex_search(h, m, std::regex(R"('fortran_order'\s*:\s*True)")))
    throw NpyError(name + ": Fortran-ordered arrays are not supported (use C order)");
  if (!std::regex_search(h, m, std::regex(R"('descr'\s*:\s*('[^']*'|\[.*\]))")))
    throw NpyError(name + ": .npy header has no descr");
  p.descr = m[1];
  if (!std::regex_search(h, m, std::regex(R"('shape'\s*:\s*\(([^)]*)\))")))
    throw NpyError(name + ": .npy header has no shape");
  const std::string dims = m[1];
  const std::regex number(R"(\d+)");
  for (std::sregex_iterator it(dims.begin(), dims.end(), number), end; it != end; ++it)
    p.shape.push_back(std::stoull(it->str()));
  p.data_offset = start + header_len;
  return p;
}

std::vector<uint8_t> read_all(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw NpyError(path + ": cannot open file");
  return std::vector<uint8_t>((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

}  // namespace

std::vector<Ray> read_rays_npy(const std::string& path) { return parse_rays_npy(read_all(path), path); }

std::vector<Ray> parse_rays_npy(const std::vector<uint8_t>& b, const std::string& path) {
  const Parsed p = parse_header(b, path);
  if (p.descr != "'<f4'") throw NpyError(path + ": rays must be float32 ('<f4'), the file has " + p.descr);
  if (p.shape.size() != 2 || p.shape[1] != 8)
    throw NpyError(path + ": rays must have shape (N, 8): ox, oy, oz, tmin, dx, dy, dz, tmax");
  const uint64_t n = p.shape[0];
  if (n > (b.size() - p.data_offset) / sizeof(Ray) || b.size() - p.data_offset != n * sizeof(Ray))
    throw NpyError(path + ": the file holds " + std::to_string(b.size() - p.data_offset) + " data bytes, shape (" +
                   std::to_string(n) + ", 8) needs " + std::to_string(n * sizeof(Ray)));
  std::vector<Ray> rays(n);
  if (n) std::memcpy(rays.data(), b.data() + p.data_offset, n * sizeof(Ray));
  return rays;
}

std::vector<uint8_t> rays_npy_bytes(const std::vector<Ray>& rays) {
  return npy_bytes("'<f4'", "(" + std::to_string(rays.size()) + ", 8)", rays.data(), rays.size() * sizeof(Ray));
}

std::vector<uint8_t> hits_npy_bytes(const std::vector<Hit>& hits) {
  return npy_bytes(kHitDescr, "(" + std::to_string(hits.size()) + ",)", hits.data(), hits.size() * sizeof(Hit));
}

namespace {

// A one-dimensional array of records T whose descr is exactly `descr`.
template <class T>
std::vector<T> parse_records(const std::vector<uint8_t>& b, const std::string& name, const char* descr,
                             const char* what) {
  const Parsed p = parse_header(b, name);
  if (p.descr != descr) throw NpyError(name + ": not " + what + " (descr " + p.descr + ")");
  if (p.shape.size() != 1) throw NpyError(name + ": hits must be one-dimensional");
  const uint64_t n = p.shape[0];
  if (b.size() - p.data_offset != n * sizeof(T)) throw NpyError(name + ": data size does not match the shape");
  std::vector<T> records(n);
  if (n) std::memcpy(records.data(), b.data() + p.data_offset, n * sizeof(T));
  return records;
}

}  // namespace

std::vector<Hit> parse_hits_npy(const std::vector<uint8_t>& b, const std::string& name) {
  return parse_records<Hit>(b, name, kHitDescr, "a hits file");
}

std::vector<uint8_t> instance_hits_npy_bytes(const std::vector<InstanceHit>& hits) {
  return npy_bytes(kInstanceHitDescr, "(" + std::to_string(hits.size()) + ",)", hits.data(),
                   hits.size() * sizeof(InstanceHit));
}

std::vector<InstanceHit> parse_instance_hits_npy(const std::vector<uint8_t>& b, const std::string& name) {
  return parse_records<InstanceHit>(b, name, kInstanceHitDescr, "an instanced scene's hits file");
}

}  // namespace qbvh16
