// load_record.h - reads one record of a section, as the widest loads its alignment allows.
//
// A record's members are 2 or 4 bytes wide, so a GPU would otherwise fetch a 24-byte quad as
// twelve 16-bit loads. Sections start on 64-byte boundaries (kSectionAlignment, checked by
// check_file) and device memory is at least that aligned, so a record whose size is a multiple
// of 16 (or 8) bytes starts on a 16-byte (or 8-byte) boundary and can be read as whole words.
// The bytes, hence every value decoded from them, are the same as a plain copy; the CPU takes
// the plain copy.
#pragma once

#include <cstdint>
#include <cstring>

#include "qbvh16/host_device.h"

namespace qbvh16 {

template <class T>
QBVH16_HD T load_record(const T* record) {
#if defined(__CUDA_ARCH__)
  T out;
  if constexpr (sizeof(T) % 16 == 0) {
    uint4 words[sizeof(T) / 16];
    QBVH16_UNROLL
    for (unsigned i = 0; i < sizeof(T) / 16; ++i) words[i] = __ldg(reinterpret_cast<const uint4*>(record) + i);
    memcpy(&out, words, sizeof(T));
  } else if constexpr (sizeof(T) % 8 == 0) {
    uint2 words[sizeof(T) / 8];
    QBVH16_UNROLL
    for (unsigned i = 0; i < sizeof(T) / 8; ++i) words[i] = __ldg(reinterpret_cast<const uint2*>(record) + i);
    memcpy(&out, words, sizeof(T));
  } else {
    out = *record;
  }
  return out;
#else
  return *record;
#endif
}

}  // namespace qbvh16
