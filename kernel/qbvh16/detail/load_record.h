// load_record.h - reads one record of a section, as the widest loads its alignment allows.
//
// A record's members are 2 or 4 bytes wide, so a GPU would otherwise fetch a 24-byte quad as
// twelve 16-bit loads. Sections start on 64-byte boundaries (kSectionAlignment, checked by
// check_file) and device memory is at least that aligned, so a record whose size is a multiple
// of 16 (or 8) bytes starts on a 16-byte (or 8-byte) boundary and can be read as whole words.
// The bytes, hence every value decoded from them, are the same as a plain copy. The CPU reads
// the record in place (a reference: a copy would cost stores and reloads on the hot path), so
// callers bind the result as `const auto&`, which holds the GPU's loaded copy as well.
#pragma once

#include <cstdint>
#include <cstring>

#include "qbvh16/detail/host_device.h"

namespace qbvh16 {

#if defined(__CUDA_ARCH__)
template <class T>
using LoadedRecord = T;
#else
template <class T>
using LoadedRecord = const T&;
#endif

template <class T>
QBVH16_HD LoadedRecord<T> load_record(const T* record) {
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

// Asks for the cache line of p (prefetch) or the lines of [begin, end) (prefetch_range) before
// they are read: a leaf's quads span up to six lines, and a CPU that fetches them one miss at a
// time stalls on each. The GPU's threads hide the latency instead, so there it is nothing.
QBVH16_HD void prefetch(const void* p) {
#if !defined(__CUDA_ARCH__)
  __builtin_prefetch(p);
#else
  (void)p;
#endif
}

QBVH16_HD void prefetch_range(const void* begin, const void* end) {
  const char* first = static_cast<const char*>(begin);
  const char* last = static_cast<const char*>(end) - 1;
  for (const char* line = first; line <= last; line += 64) prefetch(line);
  prefetch(last);
}

}  // namespace qbvh16
