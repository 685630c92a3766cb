// crc32.h - the checksum of the format: CRC-32 as in zlib, gzip and PNG (reflected polynomial
// 0xEDB88320, initial value and final xor 0xFFFFFFFF). Python's zlib.crc32 gives the same value.
#pragma once

#include <cstddef>
#include <cstdint>

namespace qbvh16 {

// Continues a CRC over more bytes: crc32(b, crc32(a)) == crc32(a + b). Start from 0.
uint32_t crc32(const void* data, size_t size, uint32_t crc = 0);

}  // namespace qbvh16
