// file_buffer.cpp - reading with the standard library only (no mmap: the runtime stays
// portable, and the checks read every byte anyway).
#include "qbvh16/detail/file_buffer.h"

#include "aligned_block.h"

#include <cstring>
#include <fstream>

#include "qbvh16/detail/format.h"
#include "qbvh16/scene.h"

namespace qbvh16 {

void FileBuffer::Free::operator()(uint8_t* p) const { free_block(p, alignment); }

FileBuffer::FileBuffer(uint64_t size) : size_(size) {
  // One extra block so that an empty file still gets a valid pointer.
  const uint64_t bytes = size + kSectionAlignment;
  const uint64_t alignment = block_alignment(bytes, kSectionAlignment);
  data_ = std::unique_ptr<uint8_t[], Free>(allocate_block(bytes, alignment), Free{alignment});
}

FileBuffer FileBuffer::copy(const void* bytes, uint64_t size) {
  FileBuffer b(size);
  if (size) std::memcpy(b.data(), bytes, size);
  return b;
}

FileBuffer FileBuffer::read(const std::string& path) {
  std::ifstream in(path, std::ios::binary | std::ios::ate);
  if (!in) throw LoadError(path + ": cannot open file");
  const std::streamoff end = in.tellg();
  if (end < 0) throw LoadError(path + ": cannot read the file's size");
  FileBuffer b{uint64_t(end)};
  in.seekg(0);
  if (end > 0 && !in.read(reinterpret_cast<char*>(b.data()), std::streamsize(end)))
    throw LoadError(path + ": read error");
  return b;
}

}  // namespace qbvh16
