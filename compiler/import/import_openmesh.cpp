// import_openmesh.cpp - PLY, OFF and ASCII STL through OpenMesh's file readers.
//
// (OBJ has a reader of its own, import_obj.cpp: OpenMesh's loses `usemtl` groups and opens the
// `mtllib` file. Binary STL is passed on to Draco, see import_draco.cpp. Draco's PLY reader was
// considered and rejected: it refuses double coordinates.)
//
// OpenMesh's readers parse the formats, but reading into a PolyMesh would lose faces: its
// ImporterT drops faces with an invalid or repeated vertex index (a degenerate triangle such as
// "3 1 1 2", which import.h promises to keep) and rebuilds non-manifold ones with duplicated
// vertices. So we hand the readers our own BaseImporter that records the vertex table and the
// polygons exactly as the file states them, with no topology at all; validation,
// triangulation (polygon_triangulation.h) and welding are then ours.
//
// What OpenMesh does NOT tell us, and so what this reader cannot provide:
//  * The ASCII STL reader drops triangles with coincident corners; we never see them. OFF and
//    PLY deliver them, and we keep the degenerate ones.
//  * The readers parse coordinates as float, so double-precision text would lose digits (a
//    small part far from the origin collapses). For ASCII OFF, mesh_file_checks.cpp
//    parses the coordinates as double too, and we take those where they agree with OpenMesh's.
//  * Non-finite numbers and truncation are not reported by the readers; mesh_file_checks.cpp
//    finds them on the raw bytes.

#include <OpenMesh/Core/IO/IOManager.hh>
#include <OpenMesh/Core/IO/Options.hh>
#include <OpenMesh/Core/IO/importer/BaseImporter.hh>

#include "import_internal.h"
#include "polygon_triangulation.h"

namespace qbvh16::compiler::detail {
namespace {

using OpenMesh::EdgeHandle;
using OpenMesh::FaceHandle;
using OpenMesh::HalfedgeHandle;
using OpenMesh::VertexHandle;
using OpenMesh::Vec2f;
using OpenMesh::Vec3d;
using OpenMesh::Vec3f;
using OpenMesh::Vec3uc;
using OpenMesh::Vec4f;
using OpenMesh::Vec4uc;

// Records vertices and polygons; every attribute callback (normals, colours, texcoords, status,
// explicit halfedge topology) is ignored because the compiler only needs positions.
class RecordingImporter final : public OpenMesh::IO::BaseImporter {
 public:
  std::vector<std::array<double, 3>> points;
  std::vector<std::vector<int>> faces;  // raw vertex indices, validated later

  VertexHandle add_vertex(const Vec3f& p) override { return push({p[0], p[1], p[2]}); }
  VertexHandle add_vertex(const Vec3d& p) override { return push({p[0], p[1], p[2]}); }
  VertexHandle add_vertex() override { return push({0.0, 0.0, 0.0}); }
  void set_point(VertexHandle vh, const Vec3f& p) override {
    if (vh.idx() >= 0 && static_cast<size_t>(vh.idx()) < points.size()) {
      points[static_cast<size_t>(vh.idx())] = {p[0], p[1], p[2]};
    }
  }

  FaceHandle add_face(const VHandles& indices) override {
    std::vector<int> face;
    face.reserve(indices.size());
    for (VertexHandle vh : indices) face.push_back(vh.idx());
    faces.push_back(std::move(face));
    return FaceHandle(static_cast<int>(faces.size() - 1));
  }

  // Halfedge-level construction (used by the OM format only, which we do not dispatch here).
  HalfedgeHandle add_edge(VertexHandle, VertexHandle) override { return HalfedgeHandle(); }
  FaceHandle add_face(HalfedgeHandle) override { return FaceHandle(); }
  void set_halfedge(VertexHandle, HalfedgeHandle) override {}
  void set_next(HalfedgeHandle, HalfedgeHandle) override {}
  void set_face(HalfedgeHandle, FaceHandle) override {}

  void add_face_texcoords(FaceHandle, VertexHandle, const std::vector<Vec2f>&) override {}
  void add_face_texcoords(FaceHandle, VertexHandle, const std::vector<Vec3f>&) override {}
  void set_face_texindex(FaceHandle, int) override {}
  void set_normal(VertexHandle, const Vec3f&) override {}
  void set_normal(VertexHandle, const Vec3d&) override {}
  void set_color(VertexHandle, const Vec3uc&) override {}
  void set_color(VertexHandle, const Vec4uc&) override {}
  void set_color(VertexHandle, const Vec3f&) override {}
  void set_color(VertexHandle, const Vec4f&) override {}
  void set_texcoord(VertexHandle, const Vec2f&) override {}
  void set_texcoord(VertexHandle, const Vec3f&) override {}
  void set_status(VertexHandle, const OpenMesh::Attributes::StatusInfo&) override {}
  void request_face_texcoords2D() override {}
  void set_texcoord(HalfedgeHandle, const Vec2f&) override {}
  void set_texcoord(HalfedgeHandle, const Vec3f&) override {}
  void set_status(HalfedgeHandle, const OpenMesh::Attributes::StatusInfo&) override {}
  void set_color(EdgeHandle, const Vec3uc&) override {}
  void set_color(EdgeHandle, const Vec4uc&) override {}
  void set_color(EdgeHandle, const Vec3f&) override {}
  void set_color(EdgeHandle, const Vec4f&) override {}
  void set_status(EdgeHandle, const OpenMesh::Attributes::StatusInfo&) override {}
  void set_normal(FaceHandle, const Vec3f&) override {}
  void set_normal(FaceHandle, const Vec3d&) override {}
  void set_color(FaceHandle, const Vec3uc&) override {}
  void set_color(FaceHandle, const Vec4uc&) override {}
  void set_color(FaceHandle, const Vec3f&) override {}
  void set_color(FaceHandle, const Vec4f&) override {}
  void set_status(FaceHandle, const OpenMesh::Attributes::StatusInfo&) override {}
  void add_texture_information(int, std::string) override {}

  size_t n_vertices() const override { return points.size(); }
  size_t n_faces() const override { return faces.size(); }
  size_t n_edges() const override { return 0; }

 private:
  VertexHandle push(const std::array<double, 3>& p) {
    points.push_back(p);
    return VertexHandle(static_cast<int>(points.size() - 1));
  }
};

}  // namespace

SourceMesh import_openmesh(const std::string& path, const std::string& ext) {
  const std::vector<char> bytes = read_file_bytes(path);
  if (ext == "stl" && classify_stl(path, bytes) == StlKind::kBinary) {
    return import_binary_stl(path);
  }
  const DeclaredCounts declared = check_mesh_file(path, ext, bytes);

  RecordingImporter importer;
  OpenMesh::IO::Options options;  // positions only; binary vs. ASCII is detected by the readers
  if (!OpenMesh::IO::IOManager().read(path, importer, options)) {
    fail(path, "OpenMesh could not parse the file (malformed or truncated?)");
  }
  if (declared.vertices && *declared.vertices != importer.points.size()) {
    fail(path, "the header declares " + std::to_string(*declared.vertices) + " vertices but " +
                   std::to_string(importer.points.size()) + " were read (truncated file?)");
  }
  if (declared.faces && *declared.faces != importer.faces.size()) {
    fail(path, "the header declares " + std::to_string(*declared.faces) + " faces but " +
                   std::to_string(importer.faces.size()) +
                   " were read (truncated file, or faces with fewer than 3 vertices?)");
  }

  SourceMesh mesh;
  mesh.positions = std::move(importer.points);
  if (declared.exact_positions.size() == mesh.positions.size()) {
    bool agree = true;
    for (size_t i = 0; agree && i < mesh.positions.size(); ++i)
      for (int a = 0; a < 3; ++a)
        agree = agree && float(declared.exact_positions[i][a]) == float(mesh.positions[i][a]);
    if (agree) mesh.positions = declared.exact_positions;
  }
  const size_t n = mesh.positions.size();
  std::vector<uint32_t> corners;  // one face's indices, range-checked
  for (size_t f = 0; f < importer.faces.size(); ++f) {
    const std::vector<int>& face = importer.faces[f];
    const std::string face_name = "face " + std::to_string(f);
    // A face with fewer than three vertices cannot be triangulated: it is an error rather than
    // silently skipped, because it means the file is not what its writer intended.
    if (face.size() < 3) {
      fail(path, face_name + " has " + std::to_string(face.size()) +
                     " vertices, a face needs at least 3");
    }
    for (int v : face) {
      if (v < 0 || static_cast<size_t>(v) >= n) {
        fail(path, face_name + " references vertex " + std::to_string(v) + ", the file has " +
                       std::to_string(n) + " vertices");
      }
    }
    // Triangles that tile the polygon exactly, concave or not (a convex one keeps its fan).
    corners.assign(face.begin(), face.end());
    triangulate_polygon(mesh.positions, corners, mesh.triangles);
  }
  mesh.triangle_material.assign(mesh.triangles.size(), 0);
  mesh.material_count = 1;
  return mesh;
}

}  // namespace qbvh16::compiler::detail
