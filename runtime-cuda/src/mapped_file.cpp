// mapped_file.cpp - mmap, madvise and munmap behind MappedFile.
#include "mapped_file.h"

#include <fcntl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <utility>

#include "qbvh16/scene.h"

namespace qbvh16::cuda {
namespace {

uint64_t page_size() {
  static const uint64_t size = uint64_t(sysconf(_SC_PAGESIZE));
  return size;
}

}  // namespace

MappedFile MappedFile::open(const std::string& path) {
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC | O_NONBLOCK);  // a FIFO must not block
  if (fd < 0) throw LoadError(path + ": cannot open file (" + std::strerror(errno) + ")");
  struct stat st {};
  if (fstat(fd, &st) != 0 || !S_ISREG(st.st_mode)) {
    ::close(fd);
    throw LoadError(path + ": not a regular file");
  }
  MappedFile f;
  f.size_ = uint64_t(st.st_size);
  if (f.size_ == 0) {
    alignas(64) static const uint8_t kEmpty[64] = {};
    f.data_ = kEmpty;
    ::close(fd);
    return f;
  }
  void* p = mmap(nullptr, size_t(f.size_), PROT_READ, MAP_PRIVATE, fd, 0);
  const int error = errno;
  ::close(fd);  // the mapping keeps the file
  if (p == MAP_FAILED) throw LoadError(path + ": cannot map the file (" + std::strerror(error) + ")");
  f.mapping_ = p;
  f.data_ = static_cast<const uint8_t*>(p);
  return f;
}

void MappedFile::release(uint64_t offset, uint64_t bytes) const {
  if (!mapping_ || bytes == 0 || offset >= size_) return;
  // Whole pages around the range: releasing a page that is read again later costs a re-read
  // from the page cache, never a wrong byte.
  const uint64_t first = offset / page_size() * page_size();
  const uint64_t end = std::min(size_, offset + bytes);
  madvise(const_cast<uint8_t*>(data_) + first, size_t(end - first), MADV_DONTNEED);
}

MappedFile::MappedFile(MappedFile&& o) noexcept
    : data_(std::exchange(o.data_, nullptr)), size_(std::exchange(o.size_, 0)),
      mapping_(std::exchange(o.mapping_, nullptr)) {}

MappedFile& MappedFile::operator=(MappedFile&& o) noexcept {
  if (this != &o) {
    if (mapping_) munmap(mapping_, size_t(size_));
    data_ = std::exchange(o.data_, nullptr);
    size_ = std::exchange(o.size_, 0);
    mapping_ = std::exchange(o.mapping_, nullptr);
  }
  return *this;
}

MappedFile::~MappedFile() {
  if (mapping_) munmap(mapping_, size_t(size_));
}

}  // namespace qbvh16::cuda
