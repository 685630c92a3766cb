// aligned_block.h - allocation of the CPU runtime's large read-mostly blocks.
//
// The file image is read at random by every ray. Blocks of a few MiB and
// more are aligned to 2 MiB and, on Linux, advised to use transparent huge pages
// (madvise(MADV_HUGEPAGE), honoured where the system's policy is "madvise" or "always"), so
// that a node fetch does not also miss the TLB. Elsewhere the advice is skipped; the bytes are
// the same either way.
#pragma once

#include <cstddef>
#include <cstdint>

namespace qbvh16 {

constexpr uint64_t kHugePageSize = uint64_t(2) << 20;

// The alignment used for a block of `size` bytes: 2 MiB for blocks of at least 4 MiB, else
// `minimum` (a power of two).
uint64_t block_alignment(uint64_t size, uint64_t minimum);

// Uninitialised bytes, aligned as block_alignment says, released with free_block().
uint8_t* allocate_block(uint64_t size, uint64_t alignment);
void free_block(uint8_t* p, uint64_t alignment);

}  // namespace qbvh16
