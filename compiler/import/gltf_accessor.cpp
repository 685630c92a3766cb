// gltf_accessor.cpp - read a glTF accessor without trusting a single number in the file.
//
// tinygltf parses the JSON and loads the buffers, but it does not check that an accessor's
// bytes lie inside its bufferView, nor that the bufferView lies inside its buffer. Each of
// those checks is done here, with overflow-safe arithmetic, before any byte is read.

#include "gltf_accessor.h"

#include "tinygltf_config.h"

#include <cstring>
#include <limits>

#include "import_internal.h"

namespace qbvh16::compiler::detail {
namespace {

struct ByteRange {
  const unsigned char* data;
  size_t size;
  size_t stride;  // the bufferView's byteStride, 0 if tightly packed
};

ByteRange view_range(const tinygltf::Model& model, int view_index, const std::string& path,
                     const std::string& what) {
  if (view_index < 0 || static_cast<size_t>(view_index) >= model.bufferViews.size()) {
    fail(path, what + "bufferView " + std::to_string(view_index) + " does not exist (the file has " +
                   std::to_string(model.bufferViews.size()) + ")");
  }
  const tinygltf::BufferView& view = model.bufferViews[static_cast<size_t>(view_index)];
  if (view.buffer < 0 || static_cast<size_t>(view.buffer) >= model.buffers.size()) {
    fail(path, what + "bufferView " + std::to_string(view_index) + " names buffer " +
                   std::to_string(view.buffer) + ", which does not exist");
  }
  const std::vector<unsigned char>& buffer = model.buffers[static_cast<size_t>(view.buffer)].data;
  if (view.byteOffset > buffer.size() || view.byteLength > buffer.size() - view.byteOffset) {
    fail(path, what + "bufferView " + std::to_string(view_index) + " (bytes " +
                   std::to_string(view.byteOffset) + " + " + std::to_string(view.byteLength) +
                   ") is out of range of buffer " + std::to_string(view.buffer) + " (" +
                   std::to_string(buffer.size()) + " bytes)");
  }
  return {buffer.data() + view.byteOffset, view.byteLength, view.byteStride};
}

size_t component_size(int type) {
  switch (type) {
    case TINYGLTF_COMPONENT_TYPE_BYTE:
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE: return 1;
    case TINYGLTF_COMPONENT_TYPE_SHORT:
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT: return 2;
    case TINYGLTF_COMPONENT_TYPE_INT:
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT:
    case TINYGLTF_COMPONENT_TYPE_FLOAT: return 4;
    case TINYGLTF_COMPONENT_TYPE_DOUBLE: return 8;
    default: return 0;
  }
}

template <typename T>
double load(const unsigned char* p) {
  T v;
  std::memcpy(&v, p, sizeof v);  // glTF data is little-endian, as is every host we build for
  return static_cast<double>(v);
}

double read_component(const unsigned char* p, int type) {
  switch (type) {
    case TINYGLTF_COMPONENT_TYPE_BYTE: return load<int8_t>(p);
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE: return load<uint8_t>(p);
    case TINYGLTF_COMPONENT_TYPE_SHORT: return load<int16_t>(p);
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT: return load<uint16_t>(p);
    case TINYGLTF_COMPONENT_TYPE_INT: return load<int32_t>(p);
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT: return load<uint32_t>(p);
    case TINYGLTF_COMPONENT_TYPE_FLOAT: return load<float>(p);
    default: return load<double>(p);
  }
}

// Checks that `count` elements of `element_size` bytes, `stride` apart, starting at `offset`,
// fit in `range`.
void check_fits(const ByteRange& range, size_t offset, size_t count, size_t element_size,
                size_t stride, const std::string& path, const std::string& what) {
  if (count == 0) return;
  const bool fits = offset <= range.size && element_size <= range.size - offset &&
                    (count - 1) <= (range.size - offset - element_size) / stride;
  if (!fits) {
    fail(path, what + std::to_string(count) + " elements of " + std::to_string(element_size) +
                   " bytes (stride " + std::to_string(stride) + ") at byte offset " +
                   std::to_string(offset) + " are out of range of a " +
                   std::to_string(range.size) + "-byte bufferView");
  }
}

}  // namespace

std::vector<double> read_accessor(const tinygltf::Model& model, int index,
                                  const AccessorRequirement& requirement,
                                  const std::string& path, const std::string& what_in) {
  const std::string what = what_in + "accessor " + std::to_string(index) + ": ";
  if (index < 0 || static_cast<size_t>(index) >= model.accessors.size()) {
    fail(path, what_in + "accessor " + std::to_string(index) + " does not exist (the file has " +
                   std::to_string(model.accessors.size()) + ")");
  }
  const tinygltf::Accessor& accessor = model.accessors[static_cast<size_t>(index)];

  const int components = tinygltf::GetNumComponentsInType(static_cast<uint32_t>(accessor.type));
  if (components != requirement.components) {
    fail(path, what + "has " + std::to_string(components) + " components per element, expected " +
                   std::to_string(requirement.components));
  }
  bool type_ok = false;
  for (int t : requirement.component_types) type_ok = type_ok || t == accessor.componentType;
  if (!type_ok) {
    fail(path, what + "component type " + std::to_string(accessor.componentType) +
                   " is not allowed here");
  }
  const size_t csize = component_size(accessor.componentType);
  const size_t element_size = csize * static_cast<size_t>(components);
  const size_t count = accessor.count;
  if (count > std::numeric_limits<uint32_t>::max()) {
    fail(path, what + "count " + std::to_string(count) + " is too large");
  }

  std::vector<double> out;
  if (accessor.bufferView >= 0) {
    const ByteRange range = view_range(model, accessor.bufferView, path, what);
    const size_t stride = range.stride != 0 ? range.stride : element_size;
    if (stride < element_size) {
      fail(path, what + "byteStride " + std::to_string(stride) + " is smaller than the " +
                     std::to_string(element_size) + "-byte element");
    }
    check_fits(range, accessor.byteOffset, count, element_size, stride, path, what);
    out.resize(count * static_cast<size_t>(components));
    for (size_t i = 0; i < count; ++i) {
      const unsigned char* element = range.data + accessor.byteOffset + i * stride;
      for (int c = 0; c < components; ++c) {
        out[i * components + c] = read_component(element + c * csize, accessor.componentType);
      }
    }
  } else {
    // No bufferView: the accessor is all zeros (and normally sparse). Without buffer data to
    // bound it, a huge count would only be an allocation bomb.
    if (count > (size_t{1} << 26)) {
      fail(path, what + "count " + std::to_string(count) + " without a bufferView is implausible");
    }
    out.assign(count * static_cast<size_t>(components), 0.0);
  }

  if (accessor.sparse.isSparse) {
    const auto& sparse = accessor.sparse;
    const std::string swhat = what + "sparse: ";
    if (sparse.count < 0 || static_cast<size_t>(sparse.count) > count) {
      fail(path, swhat + "count " + std::to_string(sparse.count) + " exceeds the accessor's " +
                     std::to_string(count));
    }
    const int itype = sparse.indices.componentType;
    if (itype != TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE &&
        itype != TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT &&
        itype != TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT) {
      fail(path, swhat + "index component type " + std::to_string(itype) + " is not allowed");
    }
    if (sparse.indices.byteOffset < 0 || sparse.values.byteOffset < 0) {
      fail(path, swhat + "negative byteOffset");
    }
    const size_t n = static_cast<size_t>(sparse.count);
    const ByteRange irange = view_range(model, sparse.indices.bufferView, path, swhat + "indices ");
    const ByteRange vrange = view_range(model, sparse.values.bufferView, path, swhat + "values ");
    const size_t isize = component_size(itype);
    // Sparse indices and values are tightly packed whatever the bufferView's byteStride says.
    check_fits(irange, static_cast<size_t>(sparse.indices.byteOffset), n, isize, isize, path,
               swhat + "indices: ");
    check_fits(vrange, static_cast<size_t>(sparse.values.byteOffset), n, element_size,
               element_size, path, swhat + "values: ");
    for (size_t i = 0; i < n; ++i) {
      const double target =
          read_component(irange.data + sparse.indices.byteOffset + i * isize, itype);
      if (target >= static_cast<double>(count)) {
        fail(path, swhat + "index " + std::to_string(static_cast<uint64_t>(target)) +
                       " is out of range (the accessor has " + std::to_string(count) +
                       " elements)");
      }
      const size_t t = static_cast<size_t>(target);
      const unsigned char* element = vrange.data + sparse.values.byteOffset + i * element_size;
      for (int c = 0; c < components; ++c) {
        out[t * components + c] = read_component(element + c * csize, accessor.componentType);
      }
    }
  }

  if (requirement.apply_normalized && accessor.normalized) {
    int bits = 0;
    bool is_signed = false;
    switch (accessor.componentType) {
      case TINYGLTF_COMPONENT_TYPE_BYTE: bits = 8; is_signed = true; break;
      case TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE: bits = 8; break;
      case TINYGLTF_COMPONENT_TYPE_SHORT: bits = 16; is_signed = true; break;
      case TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT: bits = 16; break;
      default:
        fail(path, what + "normalized is only valid for 8- and 16-bit integer components");
    }
    for (double& v : out) v = normalize_integer(v, bits, is_signed);
  }
  return out;
}

}  // namespace qbvh16::compiler::detail
