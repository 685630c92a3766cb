// huge_pages.cpp - the program's operator new: large blocks advised onto transparent huge pages.
//
// A compile allocates its large arrays stage by stage (edge tables, build records, trees,
// sections) and fills each right away, so with 4 KiB pages the kernel takes a fault per page:
// at 13.3M triangles about 990,000 of them, a fifth of the compile's processor time
// (bench/cpu/2026-12-24-compile.md). Where the kernel leaves transparent huge pages to
// madvise (/sys/kernel/mm/transparent_hugepage/enabled), a block advised before its first touch
// is faulted in 2 MiB at a time instead. glibc's own switch for this (the
// glibc.malloc.hugetlb=1 tunable) can only be set from the environment before the program
// starts, so the program advises its large blocks itself, here.
//
// Only this program replaces operator new: the libraries leave allocation to the application
// that embeds them. Under the address and thread sanitizers, which supply their own operator
// new, it is left out.
#include <sys/mman.h>

#include <algorithm>
#include <cstdint>
#include <cstdlib>
#include <new>

#if defined(__has_feature)
#if __has_feature(address_sanitizer) || __has_feature(thread_sanitizer) || __has_feature(memory_sanitizer)
#define QBVH16_SANITIZED_ALLOCATOR 1
#endif
#endif
#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__)
#define QBVH16_SANITIZED_ALLOCATOR 1
#endif

#if defined(__linux__) && defined(MADV_HUGEPAGE) && !defined(QBVH16_SANITIZED_ALLOCATOR)

namespace {

// Blocks from this size on hold at least one whole aligned huge page.
constexpr std::size_t kAdvisedBlock = std::size_t(4) << 20;
constexpr std::uintptr_t kPage = 4096;

// The advice covers the block's whole pages; it is only advice, so a refusal changes nothing.
void advise_huge_pages(void* block, std::size_t size) {
  if (size < kAdvisedBlock) return;
  const std::uintptr_t begin = (reinterpret_cast<std::uintptr_t>(block) + kPage - 1) & ~(kPage - 1);
  const std::uintptr_t end = (reinterpret_cast<std::uintptr_t>(block) + size) & ~(kPage - 1);
  if (end > begin) madvise(reinterpret_cast<void*>(begin), end - begin, MADV_HUGEPAGE);
}

void* allocate(std::size_t size) {
  void* block = std::malloc(size == 0 ? 1 : size);
  if (block) advise_huge_pages(block, size);
  return block;
}

void* allocate_aligned(std::size_t size, std::align_val_t alignment) {
  void* block = nullptr;
  const std::size_t a = std::max(sizeof(void*), static_cast<std::size_t>(alignment));
  if (posix_memalign(&block, a, size == 0 ? 1 : size) != 0) return nullptr;
  advise_huge_pages(block, size);
  return block;
}

}  // namespace

void* operator new(std::size_t size) {
  if (void* block = allocate(size)) return block;
  throw std::bad_alloc();
}
void* operator new[](std::size_t size) { return operator new(size); }
void* operator new(std::size_t size, const std::nothrow_t&) noexcept { return allocate(size); }
void* operator new[](std::size_t size, const std::nothrow_t&) noexcept { return allocate(size); }
void* operator new(std::size_t size, std::align_val_t alignment) {
  if (void* block = allocate_aligned(size, alignment)) return block;
  throw std::bad_alloc();
}
void* operator new[](std::size_t size, std::align_val_t alignment) { return operator new(size, alignment); }
void* operator new(std::size_t size, std::align_val_t alignment, const std::nothrow_t&) noexcept {
  return allocate_aligned(size, alignment);
}
void* operator new[](std::size_t size, std::align_val_t alignment, const std::nothrow_t&) noexcept {
  return allocate_aligned(size, alignment);
}

void operator delete(void* block) noexcept { std::free(block); }
void operator delete[](void* block) noexcept { std::free(block); }
void operator delete(void* block, std::size_t) noexcept { std::free(block); }
void operator delete[](void* block, std::size_t) noexcept { std::free(block); }
void operator delete(void* block, const std::nothrow_t&) noexcept { std::free(block); }
void operator delete[](void* block, const std::nothrow_t&) noexcept { std::free(block); }
void operator delete(void* block, std::align_val_t) noexcept { std::free(block); }
void operator delete[](void* block, std::align_val_t) noexcept { std::free(block); }
void operator delete(void* block, std::size_t, std::align_val_t) noexcept { std::free(block); }
void operator delete[](void* block, std::size_t, std::align_val_t) noexcept { std::free(block); }
void operator delete(void* block, std::align_val_t, const std::nothrow_t&) noexcept { std::free(block); }
void operator delete[](void* block, std::align_val_t, const std::nothrow_t&) noexcept { std::free(block); }

#endif
