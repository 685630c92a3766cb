// gltf_accessor.h - bounds-checked reading of glTF accessors.
#pragma once

#include <string>
#include <vector>

namespace tinygltf {
class Model;
}

namespace qbvh16::compiler::detail {

// Element layout an accessor must have for the caller's purpose.
struct AccessorRequirement {
  int components;               // 1 for SCALAR, 3 for VEC3
  std::vector<int> component_types;  // allowed TINYGLTF_COMPONENT_TYPE_* values
  bool apply_normalized;        // dequantize normalized integers (positions), not for indices
};

// Reads accessor `index` into count * components doubles. Honours byteOffset, byteStride and
// sparse substitution; an accessor without a bufferView reads as zeros (glTF 2.0 3.6.2).
// Every reference and byte range is validated against the loaded buffers; a violation is an
// ImportError "<path>: <what>: ...", never an out-of-bounds read.
std::vector<double> read_accessor(const tinygltf::Model& model, int index,
                                  const AccessorRequirement& requirement,
                                  const std::string& path, const std::string& what);

}  // namespace qbvh16::compiler::detail
