// writer.h - serialization of an EncodedScene as a .qbvh16 file (spec/qbvh16.md).
#pragma once

#include <cstdint>
#include <stdexcept>
#include <string>
#include <vector>

#include "encoded_scene.h"

namespace qbvh16::compiler {

// A limit of the format would be exceeded. what() says which.
class WriteError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// The bytes of the file. Checks every limit of the format first (WriteError).
std::vector<uint8_t> serialize(const EncodedScene& scene);

}  // namespace qbvh16::compiler
