// file_buffer.h - a whole file read into one 64-byte-aligned block.
//
// The alignment is the format's section alignment, so typed pointers into the sections are
// valid and the block can be uploaded to a GPU as it is. A large block is aligned to 2 MiB and,
// on Linux, asks for transparent huge pages (aligned_block.h): traversal reads it at random, and
// with 4 KiB pages nearly every node fetch of a large scene would also miss the TLB.
#pragma once

#include <cstdint>
#include <memory>
#include <string>

namespace qbvh16 {

class FileBuffer {
 public:
  FileBuffer() = default;
  explicit FileBuffer(uint64_t size);  // uninitialized bytes
  // Throws LoadError (scene.h) naming the file when it cannot be opened or read.
  static FileBuffer read(const std::string& path);
  static FileBuffer copy(const void* bytes, uint64_t size);

  uint8_t* data() { return data_.get(); }
  const uint8_t* data() const { return data_.get(); }
  uint64_t size() const { return size_; }

 private:
  struct Free {
    Free() : alignment(0) {}
    explicit Free(uint64_t a) : alignment(a) {}
    uint64_t alignment;  // what the block was allocated with
    void operator()(uint8_t* p) const;
  };
  std::unique_ptr<uint8_t[], Free> data_;
  uint64_t size_ = 0;
};

}  // namespace qbvh16
