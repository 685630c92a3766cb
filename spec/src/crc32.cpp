// crc32.cpp - CRC-32 by slicing-by-8: eight table look-ups per 8 bytes, about 1.5 GB/s per
// core, so checking a file costs little next to reading it.
#include "qbvh16/detail/crc32.h"

#include <array>
#include <cstring>

namespace qbvh16 {
namespace {

using Tables = std::array<std::array<uint32_t, 256>, 8>;

Tables make_tables() {
  Tables t{};
  for (uint32_t i = 0; i < 256; ++i) {
    uint32_t c = i;
    for (int k = 0; k < 8; ++k) c = (c & 1) ? (c >> 1) ^ 0xEDB88320u : c >> 1;
    t[0][i] = c;
  }
  for (uint32_t i = 0; i < 256; ++i)
    for (int s = 1; s < 8; ++s) t[s][i] = (t[s - 1][i] >> 8) ^ t[0][t[s - 1][i] & 0xFF];
  return t;
}

const Tables& tables() {
  static const Tables t = make_tables();
  return t;
}

}  // namespace

uint32_t crc32(const void* data, size_t size, uint32_t crc) {
  const Tables& t = tables();
  const auto* p = static_cast<const uint8_t*>(data);
  crc = ~crc;
  while (size >= 8) {
    uint32_t lo, hi;
    std::memcpy(&lo, p, 4);  // the format is little-endian, like every host we build for
    std::memcpy(&hi, p + 4, 4);
    lo ^= crc;
    crc = t[7][lo & 0xFF] ^ t[6][(lo >> 8) & 0xFF] ^ t[5][(lo >> 16) & 0xFF] ^ t[4][lo >> 24] ^
          t[3][hi & 0xFF] ^ t[2][(hi >> 8) & 0xFF] ^ t[1][(hi >> 16) & 0xFF] ^ t[0][hi >> 24];
    p += 8;
    size -= 8;
  }
  while (size--) crc = (crc >> 8) ^ t[0][(crc ^ *p++) & 0xFF];
  return ~crc;
}

namespace {

// CRC-32 is linear over GF(2): appending n zero bytes to a message multiplies its CRC register
// by a fixed 32x32 bit matrix, the n-th power of the one-zero-bit step. A matrix is its 32
// columns (column k: the image of bit k).
uint32_t matrix_times(const uint32_t* columns, uint32_t vector) {
  uint32_t sum = 0;
  for (int k = 0; vector; ++k, vector >>= 1)
    if (vector & 1) sum ^= columns[k];
  return sum;
}

void matrix_square(uint32_t* out, const uint32_t* m) {
  for (int k = 0; k < 32; ++k) out[k] = matrix_times(m, m[k]);
}

}  // namespace

uint32_t crc32_combine(uint32_t crc_a, uint32_t crc_b, uint64_t size_b) {
  if (size_b == 0) return crc_a;
  // One zero bit: shift right, folding the polynomial in when the low bit falls out.
  uint32_t odd[32], even[32];
  odd[0] = 0xEDB88320u;
  for (int k = 1; k < 32; ++k) odd[k] = 1u << (k - 1);
  matrix_square(even, odd);  // two zero bits
  matrix_square(odd, even);  // four
  // The register of a (its CRC, whose pre- and post-inversion cancel here), advanced by size_b
  // zero bytes through the powers 8, 16, 32, ... bits that size_b's binary digits select; then
  // b's CRC adds in (the inversions of b's own computation are in crc_b already).
  do {
    matrix_square(even, odd);  // the first pass: eight bits, one byte
    if (size_b & 1) crc_a = matrix_times(even, crc_a);
    size_b >>= 1;
    if (!size_b) break;
    matrix_square(odd, even);
    if (size_b & 1) crc_a = matrix_times(odd, crc_a);
    size_b >>= 1;
  } while (size_b);
  return crc_a ^ crc_b;
}

}  // namespace qbvh16
