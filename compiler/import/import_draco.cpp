// import_draco.cpp - Draco-compressed meshes: .drc files and glTF's KHR_draco_mesh_compression.
//
// Both go through draco::Decoder::DecodeMeshFromBuffer. Binary STL is here too: OpenMesh's STL
// reader drops triangles with coincident corners, Draco's StlDecoder keeps every one (but it
// reads only binary STL, and trusts the triangle count, so classify_stl() has already checked
// the file size against it). We do not use Draco's file readers or
// its glTF support: a .drc is a bare stream, and for glTF the primitive's accessors, not the
// stream, say how integer positions are to be normalized.

#include <draco/compression/decode.h>
#include <draco/core/decoder_buffer.h>
#include <draco/io/stl_decoder.h>
#include <draco/mesh/mesh.h>

#include <algorithm>
#include <cstring>

#include "import_internal.h"

namespace qbvh16::compiler::detail {

double normalize_integer(double c, int bits, bool is_signed) {
  if (is_signed) {
    const double max = bits == 8 ? 127.0 : 32767.0;
    return std::max(c / max, -1.0);
  }
  return c / (bits == 8 ? 255.0 : 65535.0);
}

namespace {

// The 8- and 16-bit integer types glTF allows for quantized positions.
bool integer_type_info(draco::DataType type, int& bits, bool& is_signed) {
  switch (type) {
    case draco::DT_INT8: bits = 8; is_signed = true; return true;
    case draco::DT_UINT8: bits = 8; is_signed = false; return true;
    case draco::DT_INT16: bits = 16; is_signed = true; return true;
    case draco::DT_UINT16: bits = 16; is_signed = false; return true;
    default: return false;
  }
}

// Positions of every point (through the attribute's point-to-value map) and the faces.
DracoGeometry geometry_from_mesh(draco::Mesh& mesh, draco::PointAttribute* attribute,
                                 std::optional<bool> gltf_normalized, const std::string& path,
                                 const std::string& where) {
  if (attribute->num_components() != 3) {
    fail(path, where + "the Draco position attribute has " +
                   std::to_string(attribute->num_components()) + " components, expected 3");
  }

  int bits = 0;
  bool is_signed = false;
  const bool is_integer = integer_type_info(attribute->data_type(), bits, is_signed);
  const bool is_float =
      attribute->data_type() == draco::DT_FLOAT32 || attribute->data_type() == draco::DT_FLOAT64;
  if (!is_integer && !is_float) {
    fail(path, where + "the Draco position attribute has an unsupported data type");
  }
  // Read integers raw and normalize ourselves, so the glTF accessor's flag can take precedence
  // over the one stored in the stream.
  const bool normalize = is_integer && gltf_normalized.value_or(attribute->normalized());
  attribute->set_normalized(false);

  DracoGeometry out;
  const uint32_t num_points = mesh.num_points();
  out.positions.resize(num_points);
  for (uint32_t i = 0; i < num_points; ++i) {
    const draco::AttributeValueIndex value = attribute->mapped_index(draco::PointIndex(i));
    double p[3];
    if (value.value() >= attribute->size() || !attribute->ConvertValue<double>(value, 3, p)) {
      fail(path, where + "corrupt Draco stream: point " + std::to_string(i) +
                     " has no position value");
    }
    for (int c = 0; c < 3; ++c) {
      out.positions[i][c] = normalize ? normalize_integer(p[c], bits, is_signed) : p[c];
    }
  }
  out.triangles.resize(mesh.num_faces());
  for (uint32_t f = 0; f < mesh.num_faces(); ++f) {
    const draco::Mesh::Face& face = mesh.face(draco::FaceIndex(f));
    for (int c = 0; c < 3; ++c) {
      const uint32_t v = face[c].value();
      if (v >= num_points) {
        fail(path, where + "corrupt Draco stream: face " + std::to_string(f) +
                       " references point " + std::to_string(v) + " of " +
                       std::to_string(num_points));
      }
      out.triangles[f][c] = v;
    }
  }
  return out;
}

}  // namespace

DracoGeometry decode_draco_mesh(const char* data, size_t size, const std::string& path,
                                const std::string& where, int position_unique_id,
                                std::optional<bool> gltf_normalized) {
  draco::DecoderBuffer buffer;
  buffer.Init(data, size);
  auto type = draco::Decoder::GetEncodedGeometryType(&buffer);
  if (!type.ok()) fail(path, where + "corrupt Draco stream: " + type.status().error_msg_string());
  if (type.value() == draco::POINT_CLOUD) {
    fail(path, where + "no triangles: the Draco stream holds a point cloud, not a mesh");
  }
  if (type.value() != draco::TRIANGULAR_MESH) {
    fail(path, where + "corrupt Draco stream: unknown geometry type");
  }

  check_draco_declared_counts(data, size, path, where);
  draco::Decoder decoder;
  auto decoded = decoder.DecodeMeshFromBuffer(&buffer);
  if (!decoded.ok()) {
    fail(path, where + "corrupt Draco stream: " + decoded.status().error_msg_string());
  }
  draco::Mesh& mesh = *decoded.value();

  draco::PointAttribute* attribute = nullptr;
  if (position_unique_id < 0) {
    const int id = mesh.GetNamedAttributeId(draco::GeometryAttribute::POSITION);
    if (id >= 0) attribute = mesh.attribute(id);
    if (!attribute) fail(path, where + "the Draco mesh has no POSITION attribute");
  } else {
    for (int i = 0; i < mesh.num_attributes(); ++i) {
      if (mesh.attribute(i)->unique_id() == static_cast<uint32_t>(position_unique_id)) {
        attribute = mesh.attribute(i);
      }
    }
    if (!attribute) {
      fail(path, where + "the Draco stream has no attribute with id " +
                     std::to_string(position_unique_id) + " (named for POSITION)");
    }
  }
  return geometry_from_mesh(mesh, attribute, gltf_normalized, path, where);
}

// A SourceMesh of one material from decoded Draco geometry (.drc and binary STL files).
static SourceMesh one_material_mesh(DracoGeometry geometry) {
  SourceMesh mesh;
  mesh.positions = std::move(geometry.positions);
  mesh.triangles = std::move(geometry.triangles);
  mesh.triangle_material.assign(mesh.triangles.size(), 0);
  mesh.material_count = 1;
  return mesh;
}

SourceMesh import_drc(const std::string& path) {
  const std::vector<char> bytes = read_file_bytes(path);
  return one_material_mesh(decode_draco_mesh(bytes.data(), bytes.size(), path, "", -1, {}));
}

}  // namespace qbvh16::compiler::detail

namespace qbvh16::compiler::detail {

SourceMesh import_binary_stl(const std::string& path) {
  std::vector<char> bytes = read_file_bytes(path);
  if (classify_stl(path, bytes) != StlKind::kBinary) fail(path, "internal error: not binary STL");
  // Draco's StlDecoder refuses any buffer starting with "solid " as ASCII, but many binary
  // writers start their 80-byte header that way and the size rule has already told them apart.
  // The header means nothing, so blank the word before handing the bytes over.
  if (std::memcmp(bytes.data(), "solid", 5) == 0) std::memset(bytes.data(), ' ', 5);
  draco::DecoderBuffer buffer;
  buffer.Init(bytes.data(), bytes.size());
  draco::StlDecoder decoder;
  auto decoded = decoder.DecodeFromBuffer(&buffer);
  if (!decoded.ok()) fail(path, "Draco's STL reader failed: " + decoded.status().error_msg_string());
  draco::Mesh& mesh = *decoded.value();
  const int id = mesh.GetNamedAttributeId(draco::GeometryAttribute::POSITION);
  if (id < 0) fail(path, "Draco's STL reader produced no positions");
  return one_material_mesh(geometry_from_mesh(mesh, mesh.attribute(id), {}, path, ""));
}

}  // namespace qbvh16::compiler::detail
