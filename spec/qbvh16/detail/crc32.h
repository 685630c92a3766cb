// crc32.h - the checksum of the format: CRC-32 as in zlib, gzip and PNG (reflected polynomial
// 0xEDB88320, initial value and final xor 0xFFFFFFFF). Python's zlib.crc32 gives the same value.
#pragma once

#include <cstddef>
#include <cstdint>

namespace qbvh16 {

// Continues a CRC over more bytes: crc32(b, crc32(a)) == crc32(a + b). Start from 0.
uint32_t crc32(const void* data, size_t size, uint32_t crc = 0);

// The CRC of a + b from crc32(a), crc32(b) and b's length, without reading either: so that the
// CRC of bytes laid out one after another can be had from pieces checked apart (in parallel).
uint32_t crc32_combine(uint32_t crc_a, uint32_t crc_b, uint64_t size_b);

}  // namespace qbvh16
