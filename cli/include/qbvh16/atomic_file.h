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

}  // namespace qbvh16
