// atomic_file.h - how the tools write their outputs (.qbvh16, .npy, images): whole or not at all.
#pragma once

#include <cstdint>
#include <stdexcept>
#include <string>
#include <vector>

namespace qbvh16 {

// The output cannot be written. what() names the file and the problem.
class WriteFileError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// Writes atomically: to a temporary file beside `path`, renamed over it only once complete,
// so a failure never leaves a partial file behind. "-" writes to standard output.
void write_file(const std::vector<uint8_t>& bytes, const std::string& path);

// The same for an output written piece by piece (a linked scene streams its objects): bytes go
// to the temporary, which commit() renames over `path`; destroyed uncommitted, it removes the
// temporary. Not for standard output.
class AtomicFile {
 public:
  explicit AtomicFile(const std::string& path);
  ~AtomicFile();
  AtomicFile(const AtomicFile&) = delete;
  AtomicFile& operator=(const AtomicFile&) = delete;

  void append(const uint8_t* data, uint64_t size);
  void patch(uint64_t offset, const uint8_t* data, uint64_t size);  // rewrite bytes already appended
  void commit();

 private:
  struct State;
  State* state_;
};

}  // namespace qbvh16
