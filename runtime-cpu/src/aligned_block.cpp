// aligned_block.cpp - aligned allocation, with the huge-page advice on Linux.
#include "aligned_block.h"

#include <new>

#if defined(__linux__)
#include <sys/mman.h>
#endif

namespace qbvh16 {

uint64_t block_alignment(uint64_t size, uint64_t minimum) {
  return size >= 2 * kHugePageSize ? kHugePageSize : minimum;
}

uint8_t* allocate_block(uint64_t size, uint64_t alignment) {
  auto* p = static_cast<uint8_t*>(::operator new(size, std::align_val_t(alignment)));
#if defined(MADV_HUGEPAGE)
  // Before the first write, so the pages are huge from the start. Only advice: ignored if the
  // kernel refuses it.
  if (alignment == kHugePageSize) madvise(p, (size + kHugePageSize - 1) / kHugePageSize * kHugePageSize, MADV_HUGEPAGE);
#endif
  return p;
}

void free_block(uint8_t* p, uint64_t alignment) { ::operator delete(p, std::align_val_t(alignment)); }

}  // namespace qbvh16
