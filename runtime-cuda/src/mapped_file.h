// mapped_file.h - a file memory-mapped read-only, whose pages can be let go once read.
//
// The CUDA runtime's loader checks and uploads a file straight from the page cache: the host
// never holds a copy, so a file larger than host memory loads. Pages the checks or the upload
// have read are released again (release()), which takes them out of this process's resident
// set; the kernel reads them back from the file if they are touched later. POSIX (mmap).
#pragma once

#include <cstdint>
#include <string>

namespace qbvh16::cuda {

class MappedFile {
 public:
  // Throws LoadError (qbvh16/scene.h) naming the file when it is not a regular file or cannot
  // be opened or mapped.
  static MappedFile open(const std::string& path);

  MappedFile(MappedFile&& other) noexcept;
  MappedFile& operator=(MappedFile&& other) noexcept;
  MappedFile(const MappedFile&) = delete;
  MappedFile& operator=(const MappedFile&) = delete;
  ~MappedFile();

  // Page-aligned (so 64-byte aligned, as check_file wants); a valid pointer even when empty.
  const uint8_t* data() const { return data_; }
  uint64_t size() const { return size_; }
  // Drops the pages of [offset, offset + bytes) from the resident set; the bytes stay readable.
  void release(uint64_t offset, uint64_t bytes) const;

 private:
  MappedFile() = default;
  const uint8_t* data_ = nullptr;
  uint64_t size_ = 0;
  void* mapping_ = nullptr;  // null for an empty file (data_ then points at a static block)
};

}  // namespace qbvh16::cuda
