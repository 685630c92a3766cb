// import.cpp - import_mesh(): choose a reader by extension, then check and weld what it read.
//
// The readers only translate a file into triangles; the checks every format needs (something
// to import, finite coordinates, consistent materials) live here once.

#include <sys/stat.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <cctype>
#include <cmath>
#include <fstream>
#include <sstream>

#include "import.h"
#include "import_internal.h"

namespace qbvh16::compiler {
namespace detail {

void fail(const std::string& path, const std::string& problem) {
  throw ImportError(path + ": " + problem);
}

std::vector<char> read_file_bytes(const std::string& path) {
  // A FIFO or a device would block the open or never end: look before opening.
  struct stat st;
  if (::stat(path.c_str(), &st) != 0) fail(path, std::string("cannot open the file: ") + std::strerror(errno));
  if (!S_ISREG(st.st_mode)) fail(path, S_ISDIR(st.st_mode) ? "is a directory" : "is not a regular file");
  std::ifstream in(path, std::ios::binary | std::ios::ate);
  if (!in) fail(path, "cannot open the file for reading");
  const std::streamoff size = in.tellg();
  if (size < 0) fail(path, "cannot determine the file size");
  if (size == 0) fail(path, "the file is empty");
  std::vector<char> bytes(static_cast<size_t>(size));
  in.seekg(0);
  if (!in.read(bytes.data(), size)) fail(path, "read error");
  return bytes;
}

void check_imported(const std::string& path, const SourceMesh& mesh) {
  if (mesh.triangles.empty()) fail(path, "no triangles in the file");
  if (mesh.triangle_material.size() != mesh.triangles.size() || mesh.material_count == 0) {
    fail(path, "internal error: material ids do not match the triangles");
  }
  for (uint32_t m : mesh.triangle_material) {
    if (m >= mesh.material_count) fail(path, "internal error: material id out of range");
  }
  // After welding only vertices some triangle uses remain, so an unused garbage vertex is
  // ignored but any used non-finite one is reported.
  for (size_t i = 0; i < mesh.positions.size(); ++i) {
    const auto& p = mesh.positions[i];
    if (!std::isfinite(p[0]) || !std::isfinite(p[1]) || !std::isfinite(p[2])) {
      std::ostringstream msg;
      msg << "a vertex used by the triangles has a non-finite coordinate (" << p[0] << ", "
          << p[1] << ", " << p[2] << ")";
      fail(path, msg.str());
    }
  }
}

}  // namespace detail

namespace {

std::string lowercase_extension(const std::string& path) {
  const size_t slash = path.find_last_of("/\\");
  const size_t dot = path.find_last_of('.');
  if (dot == std::string::npos || (slash != std::string::npos && dot < slash)) return "";
  std::string ext = path.substr(dot + 1);
  std::transform(ext.begin(), ext.end(), ext.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return ext;
}

}  // namespace

SourceMesh import_mesh(const std::string& path, const ImportOptions& options) {
  const std::string ext = lowercase_extension(path);
  SourceMesh mesh;
  if (ext == "obj") {
    mesh = detail::import_obj(path);
  } else if (ext == "ply" || ext == "off" || ext == "stl") {
    mesh = detail::import_openmesh(path, ext);
  } else if (ext == "gltf" || ext == "glb") {
    mesh = detail::import_gltf(path, options);
  } else if (ext == "drc") {
    mesh = detail::import_drc(path);
  } else {
    detail::fail(path, "unsupported file extension '" + (ext.empty() ? std::string() : "." + ext) +
                           "' (supported: .obj .ply .off .stl .gltf .glb .drc)");
  }
  if (mesh.triangles.empty()) detail::fail(path, "no triangles in the file");
  weld_positions(mesh);
  detail::check_imported(path, mesh);
  return mesh;
}

std::optional<SourceScene> import_instances(const std::string& path, const ImportOptions& options) {
  const std::string ext = lowercase_extension(path);
  if (ext != "gltf" && ext != "glb") return std::nullopt;
  std::optional<SourceScene> scene = detail::import_gltf_instances(path, options);
  if (!scene) return scene;
  for (size_t k = 0; k < scene->meshes.size(); ++k) {
    SourceMesh& mesh = scene->meshes[k];
    const std::string name = path + " (" + scene->mesh_names[k] + ")";
    if (mesh.triangles.empty()) detail::fail(name, "no triangles in the mesh");
    weld_positions(mesh);
    detail::check_imported(name, mesh);
  }
  for (const MeshInstance& inst : scene->instances)
    for (double v : inst.to_world)
      if (!std::isfinite(v)) detail::fail(path, "a node that draws a mesh has a non-finite transform");
  return scene;
}

}  // namespace qbvh16::compiler
