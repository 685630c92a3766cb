// import_test.cpp - import_mesh() on every format, generated from a real CGAL mesh.
//
// The reference is CGAL's bunny00.off (37706 vertices, 75408 triangles, closed), read by a
// small parser here that is independent of the importer, with coordinates rounded to float so
// every format can hold them exactly. Each test writes the reference in one format, imports it
// and checks: the triangle count, the welded vertex count, and the set of triangles (compared
// as position triples up to rotation, which keeps orientation), exactly unless the format
// quantizes.

#include <gtest/gtest.h>

#include <draco/compression/encode.h>
#include <draco/mesh/mesh.h>

#include <algorithm>
#include <iomanip>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <sstream>

#include "import.h"
#include "import_writers.h"

namespace {

using qbvh16::compiler::ImportError;
using qbvh16::compiler::SourceMesh;
using qbvh16::compiler::import_mesh;
using qbvh16::compiler::weld_positions;
using namespace import_test;
using nlohmann::json;

const std::string kTmp = QBVH16_TEST_TMP;
const std::string kBunny = std::string(QBVH16_CGAL_DATA) + "/bunny00.off";

struct OffHeader {
  size_t vertices = 0, faces = 0;
};

// Minimal OFF parser for the test's ground truth (triangles only, which bunny00 is).
RefMesh read_reference(const std::string& path, OffHeader* header) {
  std::ifstream in(path);
  std::string magic;
  size_t nv, nf, ne;
  in >> magic >> nv >> nf >> ne;
  if (magic != "OFF" || !in) throw std::runtime_error("bad reference " + path);
  RefMesh m;
  m.positions.resize(nv);
  for (auto& p : m.positions) {
    std::string s[3];
    in >> s[0] >> s[1] >> s[2];
    for (int c = 0; c < 3; ++c) p[c] = std::strtof(s[c].c_str(), nullptr);
  }
  m.triangles.resize(nf);
  for (auto& t : m.triangles) {
    int k;
    in >> k >> t[0] >> t[1] >> t[2];
    if (k != 3) throw std::runtime_error("reference is not all triangles");
  }
  if (!in) throw std::runtime_error("truncated reference");
  if (header) *header = {nv, nf};
  return m;
}

const RefMesh& reference() {
  static const RefMesh mesh = read_reference(kBunny, nullptr);
  return mesh;
}

SourceMesh to_source(const RefMesh& r) {
  SourceMesh m;
  for (const auto& p : r.positions) m.positions.push_back({p[0], p[1], p[2]});
  m.triangles = r.triangles;
  m.triangle_material.assign(r.triangles.size(), 0);
  return m;
}

using Tri = std::array<std::array<float, 3>, 3>;

std::array<float, 3> to_float(const std::array<double, 3>& p) { return {float(p[0]), float(p[1]), float(p[2])}; }

// Triangles as position triples, each rotated to start at its smallest corner, then sorted:
// equal for two meshes exactly when they hold the same oriented triangles. Positions compare as
// float: the reference is float data, which text formats carry as decimals that the importers
// read as double (ImportObj.KeepsDoublePrecision checks that part).
std::vector<Tri> canonical(const SourceMesh& m) {
  std::vector<Tri> out;
  out.reserve(m.triangles.size());
  for (const auto& t : m.triangles) {
    Tri tri{to_float(m.positions[t[0]]), to_float(m.positions[t[1]]), to_float(m.positions[t[2]])};
    const int first = static_cast<int>(std::min_element(tri.begin(), tri.end()) - tri.begin());
    std::rotate(tri.begin(), tri.begin() + first, tri.end());
    out.push_back(tri);
  }
  std::sort(out.begin(), out.end());
  return out;
}

// The checks every lossless format must pass.
void expect_same_mesh(const std::string& path, const SourceMesh& expected) {
  SourceMesh got;
  ASSERT_NO_THROW(got = import_mesh(path)) << path;
  EXPECT_EQ(got.triangles.size(), expected.triangles.size()) << path;
  EXPECT_EQ(got.positions.size(), expected.positions.size()) << path;
  EXPECT_EQ(got.material_count, 1u);
  EXPECT_EQ(got.triangle_material.size(), got.triangles.size());
  EXPECT_TRUE(canonical(got) == canonical(expected)) << path << ": triangles differ";
}

std::string tmp(const std::string& name) { return kTmp + "/" + name; }

// Expects import_mesh(path) to throw an ImportError whose message names the file and contains
// `word`.
void expect_error(const std::string& path, const std::string& word) {
  const std::string name = path.substr(path.find_last_of('/') + 1);
  try {
    import_mesh(path);
    ADD_FAILURE() << path << ": expected an ImportError mentioning '" << word << "'";
  } catch (const ImportError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find(name), std::string::npos) << what;
    EXPECT_NE(what.find(word), std::string::npos) << "expected '" << word << "' in: " << what;
  }
}

// Writes `text` to the scratch file `name`, then expects its import to fail as expect_error says.
void expect_text_error(const std::string& name, const std::string& text, const std::string& word) {
  write_text(tmp(name), text);
  expect_error(tmp(name), word);
}

// ---- glTF builders --------------------------------------------------------------------------

std::vector<char> float_positions(const RefMesh& m, int stride) {
  std::vector<char> out;
  for (const auto& p : m.positions) {
    append(out, p);
    for (int pad = 12; pad < stride; ++pad) out.push_back(0);
  }
  return out;
}

std::vector<char> u32_indices(const RefMesh& m) {
  std::vector<char> out;
  for (const auto& t : m.triangles) {
    for (uint32_t v : t) append(out, v);
  }
  return out;
}

// One mesh with one indexed float primitive, one node. Positions use byteStride 16.
Gltf plain_gltf(const RefMesh& m) {
  Gltf g = new_gltf();
  const int pv = add_view(g, float_positions(m, 16), 16);
  const int iv = add_view(g, u32_indices(m));
  const int pa = add_accessor(g, {{"bufferView", pv}, {"componentType", 5126},
                                  {"count", m.positions.size()}, {"type", "VEC3"}});
  const int ia = add_accessor(g, {{"bufferView", iv}, {"componentType", 5125},
                                  {"count", 3 * m.triangles.size()}, {"type", "SCALAR"}});
  g.doc["meshes"] = {{{"primitives", {{{"attributes", {{"POSITION", pa}}}, {"indices", ia}}}}}};
  g.doc["nodes"] = {{{"mesh", 0}}};
  g.doc["scenes"] = {{{"nodes", {0}}}};
  g.doc["scene"] = 0;
  return g;
}

draco::EncoderBuffer draco_encode(const RefMesh& r, int* position_id) {
  draco::Mesh mesh;
  mesh.set_num_points(static_cast<uint32_t>(r.positions.size()));
  draco::GeometryAttribute pos;
  pos.Init(draco::GeometryAttribute::POSITION, nullptr, 3, draco::DT_FLOAT32, false,
           sizeof(float) * 3, 0);
  const int id = mesh.AddAttribute(pos, true, static_cast<uint32_t>(r.positions.size()));
  for (size_t i = 0; i < r.positions.size(); ++i) {
    mesh.attribute(id)->SetAttributeValue(draco::AttributeValueIndex(static_cast<uint32_t>(i)),
                                          r.positions[i].data());
  }
  for (const auto& t : r.triangles) {
    mesh.AddFace({draco::PointIndex(t[0]), draco::PointIndex(t[1]), draco::PointIndex(t[2])});
  }
  draco::Encoder encoder;  // no quantization set: positions are encoded losslessly
  encoder.SetSpeedOptions(5, 5);
  draco::EncoderBuffer buffer;
  const draco::Status status = encoder.EncodeMeshToBuffer(mesh, &buffer);
  if (!status.ok()) throw std::runtime_error(status.error_msg_string());
  if (position_id) *position_id = static_cast<int>(mesh.attribute(id)->unique_id());
  return buffer;
}

Gltf draco_gltf(const RefMesh& r) {
  int position_id = 0;
  draco::EncoderBuffer encoded = draco_encode(r, &position_id);
  Gltf g = new_gltf();
  const int view = add_view(g, std::vector<char>(encoded.data(), encoded.data() + encoded.size()));
  const int pa = add_accessor(g, {{"componentType", 5126}, {"count", r.positions.size()},
                                  {"type", "VEC3"}});
  const int ia = add_accessor(g, {{"componentType", 5125}, {"count", 3 * r.triangles.size()},
                                  {"type", "SCALAR"}});
  g.doc["extensionsUsed"] = {"KHR_draco_mesh_compression"};
  g.doc["extensionsRequired"] = {"KHR_draco_mesh_compression"};
  g.doc["meshes"] = {{{"primitives",
                       {{{"attributes", {{"POSITION", pa}}},
                         {"indices", ia},
                         {"extensions",
                          {{"KHR_draco_mesh_compression",
                            {{"bufferView", view}, {"attributes", {{"POSITION", position_id}}}}}}}}}}}};
  g.doc["nodes"] = {{{"mesh", 0}}};
  g.doc["scenes"] = {{{"nodes", {0}}}};
  g.doc["scene"] = 0;
  return g;
}

// ---- lossless formats -----------------------------------------------------------------------

TEST(ImportOff, MatchesTheFilesOwnHeaderCounts) {
  OffHeader header;
  const RefMesh ref = read_reference(kBunny, &header);
  SourceMesh got = import_mesh(kBunny);
  EXPECT_EQ(got.triangles.size(), header.faces);
  // bunny00 is closed and every vertex is used and distinct, so welding keeps them all.
  EXPECT_EQ(got.positions.size(), header.vertices);
  EXPECT_TRUE(canonical(got) == canonical(to_source(ref)));
}

// A small part far from the origin: its digits survive the import (OpenMesh alone reads float,
// which would put all these vertices on one point), in OBJ and in ASCII OFF.
TEST(ImportText, KeepsDoublePrecision) {
  const double base = 1.0e7;
  const double xs[4] = {base, base + 1e-3, base + 2e-3, base + 3.5e-3};
  {
    std::ofstream obj(tmp("far.obj"));
    for (double x : xs) obj << std::setprecision(17) << "v " << x << " " << x - base << " " << -x << "\n";
    obj << "f 1 2 3\nf 1 3 4\n";
  }
  {
    std::ofstream off(tmp("far.off"));
    off << "OFF\n4 2 0\n";
    for (double x : xs) off << std::setprecision(17) << x << " " << x - base << " " << -x << "\n";
    off << "3 0 1 2\n3 0 2 3\n";
  }
  for (const char* name : {"far.obj", "far.off"}) {
    const SourceMesh m = import_mesh(tmp(name));
    ASSERT_EQ(m.positions.size(), 4u) << name;
    for (const auto& p : m.positions) {
      bool found = false;
      for (double x : xs) found = found || (p[0] == x && p[1] == x - base && p[2] == -x);
      EXPECT_TRUE(found) << name << ": " << std::setprecision(17) << p[0] << " is not one of the file's values";
    }
  }
}

TEST(ImportFormats, Obj) {
  write_obj(tmp("ref.obj"), reference());
  expect_same_mesh(tmp("ref.obj"), to_source(reference()));
}

TEST(ImportFormats, Off) {
  write_off(tmp("ref.off"), reference());
  expect_same_mesh(tmp("ref.off"), to_source(reference()));
}

TEST(ImportFormats, PlyAscii) {
  write_ply(tmp("ref_ascii.ply"), reference(), false);
  expect_same_mesh(tmp("ref_ascii.ply"), to_source(reference()));
}

TEST(ImportFormats, PlyBinary) {
  write_ply(tmp("ref_binary.ply"), reference(), true);
  expect_same_mesh(tmp("ref_binary.ply"), to_source(reference()));
}

// STL is a triangle soup: only welding recovers the indexed mesh's vertex count.
TEST(ImportFormats, StlAscii) {
  write_stl(tmp("ref_ascii.stl"), reference(), false);
  expect_same_mesh(tmp("ref_ascii.stl"), to_source(reference()));
}

TEST(ImportFormats, StlBinary) {
  write_stl(tmp("ref_binary.stl"), reference(), true);
  expect_same_mesh(tmp("ref_binary.stl"), to_source(reference()));
}

TEST(ImportFormats, GltfWithExternalBin) {
  write_gltf(tmp("ref.gltf"), plain_gltf(reference()), "ref.bin");
  expect_same_mesh(tmp("ref.gltf"), to_source(reference()));
}

TEST(ImportFormats, Glb) {
  write_bytes(tmp("ref.glb"), glb_bytes(plain_gltf(reference())));
  expect_same_mesh(tmp("ref.glb"), to_source(reference()));
}

TEST(ImportFormats, GltfDraco) {
  write_gltf(tmp("ref_draco.gltf"), draco_gltf(reference()), "ref_draco.bin");
  expect_same_mesh(tmp("ref_draco.gltf"), to_source(reference()));
}

TEST(ImportFormats, GlbDraco) {
  write_bytes(tmp("ref_draco.glb"), glb_bytes(draco_gltf(reference())));
  expect_same_mesh(tmp("ref_draco.glb"), to_source(reference()));
}

TEST(ImportFormats, Drc) {
  draco::EncoderBuffer encoded = draco_encode(reference(), nullptr);
  write_bytes(tmp("ref.drc"), std::vector<char>(encoded.data(), encoded.data() + encoded.size()));
  expect_same_mesh(tmp("ref.drc"), to_source(reference()));
}

TEST(ImportFormats, UppercaseExtension) {
  write_bytes(tmp("REF_UPPER.GLB"), glb_bytes(plain_gltf(reference())));
  expect_same_mesh(tmp("REF_UPPER.GLB"), to_source(reference()));
}

// ---- KHR_mesh_quantization ------------------------------------------------------------------

// int16 normalized positions in [-1, 1], with the node's scale and translation mapping them
// back to the bunny's bounding box.
TEST(ImportGltf, QuantizedPositionsReconstructWithinOneStep) {
  const RefMesh& r = reference();
  std::array<double, 3> lo{1e30, 1e30, 1e30}, hi{-1e30, -1e30, -1e30};
  for (const auto& p : r.positions) {
    for (int c = 0; c < 3; ++c) {
      lo[c] = std::min<double>(lo[c], p[c]);
      hi[c] = std::max<double>(hi[c], p[c]);
    }
  }
  std::array<double, 3> t;
  double s = 0;
  for (int c = 0; c < 3; ++c) {
    t[c] = 0.5 * (lo[c] + hi[c]);
    s = std::max(s, 0.5 * (hi[c] - lo[c]));
  }
  std::vector<char> bytes;
  SourceMesh expected = to_source(r);
  for (size_t i = 0; i < r.positions.size(); ++i) {
    for (int c = 0; c < 3; ++c) {
      const long q = std::lround((r.positions[i][c] - t[c]) / s * 32767.0);
      const int16_t q16 = static_cast<int16_t>(std::clamp(q, -32767L, 32767L));
      append(bytes, q16);
      // What a conforming reader computes: dequantize, then the node's T * S.
      expected.positions[i][c] = std::max(q16 / 32767.0, -1.0) * s + t[c];
    }
    append(bytes, int16_t{0});  // pad each element to the 8-byte stride glTF requires
  }
  weld_positions(expected);

  Gltf g = new_gltf();
  const int pv = add_view(g, bytes, 8);
  const int iv = add_view(g, u32_indices(r));
  const int pa = add_accessor(g, {{"bufferView", pv}, {"componentType", 5122},
                                  {"normalized", true}, {"count", r.positions.size()},
                                  {"type", "VEC3"}});
  const int ia = add_accessor(g, {{"bufferView", iv}, {"componentType", 5125},
                                  {"count", 3 * r.triangles.size()}, {"type", "SCALAR"}});
  g.doc["extensionsUsed"] = {"KHR_mesh_quantization"};
  g.doc["extensionsRequired"] = {"KHR_mesh_quantization"};
  g.doc["meshes"] = {{{"primitives", {{{"attributes", {{"POSITION", pa}}}, {"indices", ia}}}}}};
  g.doc["nodes"] = {{{"mesh", 0}, {"scale", {s, s, s}}, {"translation", {t[0], t[1], t[2]}}}};
  g.doc["scenes"] = {{{"nodes", {0}}}};
  write_gltf(tmp("ref_quantized.gltf"), g, "ref_quantized.bin");

  const SourceMesh got = import_mesh(tmp("ref_quantized.gltf"));
  EXPECT_EQ(got.triangles.size(), r.triangles.size());
  EXPECT_EQ(got.positions.size(), expected.positions.size());
  EXPECT_EQ(expected.positions.size(), r.positions.size()) << "16 bits should keep bunny vertices apart";
  EXPECT_TRUE(canonical(got) == canonical(expected));
  // And against the unquantized source: every reconstructed vertex lies within half a
  // quantization step (plus double rounding) of the float it encodes.
  const double step = s / 32767.0;
  double worst = 0;
  for (const auto& p : r.positions) {
    for (int c = 0; c < 3; ++c) {
      const long q = std::clamp(std::lround((p[c] - t[c]) / s * 32767.0), -32767L, 32767L);
      const double back = std::max(static_cast<double>(q) / 32767.0, -1.0) * s + t[c];
      worst = std::max(worst, std::abs(back - static_cast<double>(p[c])));
    }
  }
  EXPECT_LE(worst, 0.5 * step * (1 + 1e-9));
}

// ---- scene graph and materials --------------------------------------------------------------

TEST(ImportGltf, NodeTransformsInstanceTheMesh) {
  const RefMesh& r = reference();
  Gltf g = plain_gltf(r);
  g.doc["nodes"] = {{{"children", {1, 2}}},
                    {{"mesh", 0}, {"translation", {10.0, 0.0, 0.0}}},
                    {{"mesh", 0}, {"translation", {-10.0, 0.0, 0.0}}}};
  write_bytes(tmp("two_instances.glb"), glb_bytes(g));
  const SourceMesh got = import_mesh(tmp("two_instances.glb"));
  EXPECT_EQ(got.triangles.size(), 2 * r.triangles.size());
  EXPECT_EQ(got.positions.size(), 2 * r.positions.size());

  std::array<double, 3> lo{1e30, 1e30, 1e30}, hi{-1e30, -1e30, -1e30}, rlo = lo, rhi = hi;
  for (const auto& p : got.positions) {
    for (int c = 0; c < 3; ++c) lo[c] = std::min(lo[c], p[c]), hi[c] = std::max(hi[c], p[c]);
  }
  for (const auto& p : r.positions) {
    for (int c = 0; c < 3; ++c) rlo[c] = std::min<double>(rlo[c], p[c]), rhi[c] = std::max<double>(rhi[c], p[c]);
  }
  EXPECT_EQ(lo[0], rlo[0] - 10.0);
  EXPECT_EQ(hi[0], rhi[0] + 10.0);
  for (int c = 1; c < 3; ++c) {
    EXPECT_EQ(lo[c], rlo[c]);
    EXPECT_EQ(hi[c], rhi[c]);
  }
}

TEST(ImportGltf, MirroringNodeKeepsOrientation) {
  // A scale of -1 in x flips handedness; glTF then reverses the winding, so the imported
  // triangles must be the mirrored ones with two corners swapped.
  RefMesh tri;
  tri.positions = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}};
  tri.triangles = {{0, 1, 2}};
  Gltf g = plain_gltf(tri);
  g.doc["nodes"][0]["scale"] = {-1.0, 1.0, 1.0};
  write_bytes(tmp("mirror.glb"), glb_bytes(g));
  const SourceMesh got = import_mesh(tmp("mirror.glb"));
  ASSERT_EQ(got.triangles.size(), 1u);
  const auto& p = got.positions;
  const auto& t = got.triangles[0];
  // Normal of the imported triangle: must still face +z (counter-clockwise seen from +z).
  const double ux = p[t[1]][0] - p[t[0]][0], uy = p[t[1]][1] - p[t[0]][1];
  const double vx = p[t[2]][0] - p[t[0]][0], vy = p[t[2]][1] - p[t[0]][1];
  EXPECT_GT(ux * vy - uy * vx, 0.0);
}

TEST(ImportGltf, TwoMaterialsInOrderOfFirstUse) {
  const RefMesh& r = reference();
  Gltf g = plain_gltf(r);
  // Split the index accessor in two halves (the second through a byteOffset), material 1 first.
  const size_t half = r.triangles.size() / 2;
  auto& acc = g.doc["accessors"];
  acc[1]["count"] = 3 * half;
  acc.push_back({{"bufferView", 1}, {"byteOffset", 12 * half}, {"componentType", 5125},
                 {"count", 3 * (r.triangles.size() - half)}, {"type", "SCALAR"}});
  g.doc["materials"] = {{{"name", "a"}}, {{"name", "b"}}};
  g.doc["meshes"][0]["primitives"] = {
      {{"attributes", {{"POSITION", 0}}}, {"indices", 1}, {"material", 1}},
      {{"attributes", {{"POSITION", 0}}}, {"indices", 2}, {"material", 0}}};
  write_gltf(tmp("materials.gltf"), g, "materials.bin");
  const SourceMesh got = import_mesh(tmp("materials.gltf"));
  ASSERT_EQ(got.triangles.size(), r.triangles.size());
  EXPECT_EQ(got.material_count, 2u);
  EXPECT_EQ(got.positions.size(), r.positions.size());  // the halves share welded vertices
  for (size_t i = 0; i < got.triangles.size(); ++i) {
    ASSERT_EQ(got.triangle_material[i], i < half ? 0u : 1u) << "triangle " << i;
  }
}

// ---- OBJ statements the old reader (OpenMesh's) lost ------------------------------------------

TEST(ImportObj, UsemtlGroupsBecomeMaterialIdsInOrderOfFirstUse) {
  // Faces before any usemtl are a material of their own; a group used again keeps its id; a
  // usemtl that no face follows takes no id.
  const std::string v = "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 2 0 0\nv 2 1 0\n";
  write_text(tmp("materials.obj"), "mtllib materials.mtl\n" + v +
                                       "f 1 2 3\n"
                                       "usemtl red\nf 1 3 4\n"
                                       "usemtl unused\nusemtl blue\nf 2 5 6\nf 2 6 3\n"
                                       "usemtl red\nf 3 6 4\n");
  const SourceMesh got = import_mesh(tmp("materials.obj"));
  ASSERT_EQ(got.triangles.size(), 5u);
  EXPECT_EQ(got.material_count, 3u);
  EXPECT_EQ(got.triangle_material, (std::vector<uint32_t>{0, 1, 2, 2, 1}));
  // Every face in one group: one material, the old behaviour for every OBJ.
  write_text(tmp("one_material.obj"), v + "usemtl only\nf 1 2 3\nf 1 3 4\n");
  const SourceMesh one = import_mesh(tmp("one_material.obj"));
  EXPECT_EQ(one.material_count, 1u);
  EXPECT_EQ(one.triangle_material, (std::vector<uint32_t>{0, 0}));
}

TEST(ImportObj, KeepsRepeatedVertexFacesContinuationsAndDoubles) {
  // "f 1 1 2" is a degenerate triangle, kept as import.h promises (OpenMesh dropped it); a
  // trailing backslash continues a line; coordinates keep every double digit.
  write_text(tmp("statements.obj"),
             "# comment\no part\ng group\ns 1\nvt 0 0\nvn 0 0 1\n"
             "v 0.10000000000000001 0 0\nv 1 0 0 1.0\nv +0 1 0 0.5 0.5 0.5\n"
             "f 1/1/1 2//1 \\\n  3/1 # inline comment\n"
             "f 1 1 2\nl 1 2\np 3\n");
  const SourceMesh got = import_mesh(tmp("statements.obj"));
  ASSERT_EQ(got.triangles.size(), 2u);
  EXPECT_EQ(got.positions[0][0], 0.10000000000000001);
  EXPECT_NE(float(got.positions[0][0]), got.positions[0][0]);
  EXPECT_EQ(got.triangles[1][0], got.triangles[1][1]) << "the repeated corner is kept";
}

TEST(ImportGltf, NonIndexedStripAndSparse) {
  // A two-triangle strip, unindexed, whose base positions are zeros with every vertex supplied
  // by a sparse substitution: exercises strips, missing indices and sparse accessors together.
  Gltf g = new_gltf();
  std::vector<char> idx, val;
  const float pts[4][3] = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {1, 1, 0}};
  for (uint16_t i = 0; i < 4; ++i) append(idx, i);
  for (const auto& p : pts) append(val, std::array<float, 3>{p[0], p[1], p[2]});
  const int iv = add_view(g, idx);
  const int vv = add_view(g, val);
  const int pa = add_accessor(
      g, {{"componentType", 5126}, {"count", 4}, {"type", "VEC3"},
          {"sparse", {{"count", 4},
                      {"indices", {{"bufferView", iv}, {"componentType", 5123}}},
                      {"values", {{"bufferView", vv}}}}}});
  g.doc["meshes"] = {{{"primitives", {{{"attributes", {{"POSITION", pa}}}, {"mode", 5}}}}}};
  write_bytes(tmp("strip.glb"), glb_bytes(g));  // no scenes: every mesh is taken as is
  const SourceMesh got = import_mesh(tmp("strip.glb"));
  ASSERT_EQ(got.triangles.size(), 2u);
  EXPECT_EQ(got.positions.size(), 4u);
  EXPECT_EQ(got.positions[3], (std::array<double, 3>{1, 1, 0}));
  // Strip order: (0 1 2), then (2 1 3) rewound as (1 0 2)-style swap -> corners {1,2,3}.
  EXPECT_EQ(got.triangles[0], (std::array<uint32_t, 3>{0, 1, 2}));
  EXPECT_EQ(got.triangles[1], (std::array<uint32_t, 3>{2, 1, 3}));
}

// ---- weld_positions -------------------------------------------------------------------------

TEST(Weld, FirstUseOrderSignedZeroAndUnusedVertices) {
  SourceMesh m;
  m.positions = {{5, 5, 5}, {1, 0, 0}, {0.0, 0, 0}, {-0.0, 0, 0}, {0, 1, 0}, {1, 0, 0}};
  m.triangles = {{1, 2, 4}, {5, 3, 4}};
  m.triangle_material = {0, 0};
  weld_positions(m);
  ASSERT_EQ(m.positions.size(), 3u);  // {5,5,5} unused; -0 == +0; the two {1,0,0} merge
  EXPECT_EQ(m.positions[0], (std::array<double, 3>{1, 0, 0}));
  EXPECT_EQ(m.triangles[0], (std::array<uint32_t, 3>{0, 1, 2}));
  EXPECT_EQ(m.triangles[1], (std::array<uint32_t, 3>{0, 1, 2}));
}

// ---- errors ---------------------------------------------------------------------------------

TEST(ImportErrors, EmptyFileOfEachFormat) {
  for (const char* ext : {"obj", "ply", "off", "stl", "gltf", "glb", "drc"}) {
    const std::string path = tmp(std::string("empty.") + ext);
    write_text(path, "");
    expect_error(path, "empty");
  }
}

TEST(ImportErrors, UnknownExtensionListsSupportedOnes) {
  expect_text_error("mesh.xyz", "1 2 3\n", ".obj .ply .off .stl .gltf .glb .drc");
}

TEST(ImportErrors, TruncatedGlb) {
  std::vector<char> bytes = glb_bytes(plain_gltf(reference()));
  bytes.resize(bytes.size() / 2);  // the length field still says the full size
  write_bytes(tmp("truncated.glb"), bytes);
  expect_error(tmp("truncated.glb"), "length field says");
}

TEST(ImportErrors, GltfWithMissingBufferFile) {
  Gltf g = plain_gltf(reference());
  write_gltf(tmp("missing_bin.gltf"), g, "missing_bin.bin");
  std::remove(tmp("missing_bin.bin").c_str());
  expect_error(tmp("missing_bin.gltf"), "missing_bin.bin");
}

TEST(ImportErrors, OutOfRangeAccessor) {
  Gltf g = plain_gltf(reference());
  g.doc["accessors"][0]["count"] = reference().positions.size() + 1;
  write_bytes(tmp("bad_accessor.glb"), glb_bytes(g));
  expect_error(tmp("bad_accessor.glb"), "out of range");

  Gltf h = plain_gltf(reference());
  h.doc["bufferViews"][1]["byteLength"] = 1u << 30;  // past the end of the buffer
  write_bytes(tmp("bad_view.glb"), glb_bytes(h));
  expect_error(tmp("bad_view.glb"), "out of range");

  Gltf k = plain_gltf(reference());
  k.doc["meshes"][0]["primitives"][0]["attributes"]["POSITION"] = 99;
  write_bytes(tmp("bad_accessor_index.glb"), glb_bytes(k));
  expect_error(tmp("bad_accessor_index.glb"), "does not exist");
}

TEST(ImportErrors, IndexBeyondPositions) {
  RefMesh tri;
  tri.positions = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}};
  tri.triangles = {{0, 1, 7}};
  write_bytes(tmp("bad_index.glb"), glb_bytes(plain_gltf(tri)));
  expect_error(tmp("bad_index.glb"), "index 7");
}

TEST(ImportErrors, UnsupportedRequiredExtension) {
  Gltf g = plain_gltf(reference());
  g.doc["extensionsRequired"] = {"KHR_materials_variants", "EXT_meshopt_compression"};
  write_bytes(tmp("meshopt.glb"), glb_bytes(g));
  expect_error(tmp("meshopt.glb"), "EXT_meshopt_compression");
}

TEST(ImportErrors, CorruptDracoStream) {
  draco::EncoderBuffer encoded = draco_encode(reference(), nullptr);
  std::vector<char> bytes(encoded.data(), encoded.data() + encoded.size());
  std::vector<char> cut(bytes.begin(), bytes.begin() + bytes.size() / 3);
  write_bytes(tmp("corrupt.drc"), cut);
  expect_error(tmp("corrupt.drc"), "Draco");

  expect_text_error("garbage.drc", "this is not a draco stream at all", "corrupt Draco stream");

  Gltf g = draco_gltf(reference());
  g.bin.resize(g.bin.size() / 3);  // the bufferView now overruns the buffer
  write_bytes(tmp("corrupt_draco.glb"), glb_bytes(g));
  expect_error(tmp("corrupt_draco.glb"), "out of range");

  Gltf h = draco_gltf(reference());
  for (size_t i = 8; i < h.bin.size(); i += 7) h.bin[i] = static_cast<char>(h.bin[i] ^ 0x5A);
  write_bytes(tmp("scrambled_draco.glb"), glb_bytes(h));
  expect_error(tmp("scrambled_draco.glb"), "Draco");
}

TEST(ImportErrors, DracoPointCloudHasNoTriangles) {
  draco::PointCloud cloud;
  cloud.set_num_points(3);
  draco::GeometryAttribute pos;
  pos.Init(draco::GeometryAttribute::POSITION, nullptr, 3, draco::DT_FLOAT32, false, 12, 0);
  const int id = cloud.AddAttribute(pos, true, 3);
  const float pts[3][3] = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}};
  for (uint32_t i = 0; i < 3; ++i) {
    cloud.attribute(id)->SetAttributeValue(draco::AttributeValueIndex(i), pts[i]);
  }
  draco::Encoder encoder;
  draco::EncoderBuffer buffer;
  ASSERT_TRUE(encoder.EncodePointCloudToBuffer(cloud, &buffer).ok());
  write_bytes(tmp("cloud.drc"), std::vector<char>(buffer.data(), buffer.data() + buffer.size()));
  expect_error(tmp("cloud.drc"), "no triangles");
}

TEST(ImportErrors, ObjFaceIndices) {
  const std::string verts = "v 0 0 0\nv 1 0 0\nv 0 1 0\n";
  expect_text_error("obj_beyond.obj", verts + "f 1 2 3\nf 1 2 900\n",
                    "face 2 references vertex 900, the file has 3");
  expect_text_error("obj_zero.obj", verts + "f 0 1 2\n", "references vertex 0");
  expect_text_error("obj_negative.obj", verts + "f -1 -2 -4\n", "negative");
  // In range negative (relative) indices are fine.
  write_text(tmp("obj_relative.obj"), verts + "f -3 -2 -1\n");
  EXPECT_EQ(import_mesh(tmp("obj_relative.obj")).triangles.size(), 1u);
}

// A face with fewer than three vertices is an error in every format. OpenMesh's OBJ reader
// drops such faces silently, so for OBJ the raw-byte check finds them (a file cut inside a
// face line looks exactly like this).
TEST(ImportErrors, FaceWithFewerThanThreeVertices) {
  expect_text_error("short_face.off", "OFF\n3 2 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n2 0 1\n",
                    "needs at least 3");
  expect_text_error("short_face.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\nf 1 2\n", "needs at least 3");
}

// OBJ declares no counts, so a cut at a line end cannot be told from a smaller file; a cut
// inside a face or vertex line can, and is an error.
TEST(ImportErrors, ObjCutInsideALine) {
  const std::string head = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nf 1 2 3\n";
  expect_text_error("cut_face.obj", head + "f 2 4", "needs at least 3");
  expect_text_error("cut_vertex.obj", head + "v 0.5 0.", "fewer than 3 coordinates");
}

TEST(ImportErrors, TruncatedTextAndBinaryFiles) {
  expect_text_error("truncated.off", "OFF\n3 2 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n", "truncated");
  write_stl(tmp("truncated.stl"), reference(), true);
  std::ifstream in(tmp("truncated.stl"), std::ios::binary);
  std::vector<char> bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  bytes.resize(bytes.size() - 25);
  write_bytes(tmp("truncated.stl"), bytes);
  expect_error(tmp("truncated.stl"), "truncated");
  expect_text_error("truncated.ply", "ply\nformat ascii 1.0\nelement vertex 3\n", "truncated");
}

TEST(ImportErrors, NanCoordinate) {
  expect_text_error("nan.obj", "v 0 0 0\nv nan 0 0\nv 0 1 0\nf 1 2 3\n", "non-finite");
  expect_text_error("nan.off", "OFF\n3 1 0\n0 0 0\n1 inf 0\n0 1 0\n3 0 1 2\n", "non-finite");
  RefMesh tri;
  tri.positions = {{0, 0, 0}, {NAN, 0, 0}, {0, 1, 0}};
  tri.triangles = {{0, 1, 2}};
  write_stl(tmp("nan.stl"), tri, true);
  expect_error(tmp("nan.stl"), "non-finite");
  write_ply(tmp("nan.ply"), tri, true);
  expect_error(tmp("nan.ply"), "non-finite");
  write_bytes(tmp("nan.glb"), glb_bytes(plain_gltf(tri)));
  expect_error(tmp("nan.glb"), "non-finite");
}

TEST(ImportErrors, NoTriangles) {
  expect_text_error("points_only.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\n", "no triangles");
  RefMesh tri;
  tri.positions = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}};
  tri.triangles = {{0, 1, 2}};
  Gltf g = plain_gltf(tri);
  g.doc["meshes"][0]["primitives"][0]["mode"] = 1;  // lines: skipped, leaving nothing
  write_bytes(tmp("lines.glb"), glb_bytes(g));
  expect_error(tmp("lines.glb"), "no triangles");
}


// ---- inputs found by fuzz/run_fuzz_import.sh (libFuzzer) --------------------------------------
// Each crashed, hung or exhausted memory inside OpenMesh or Draco before mesh_file_checks.cpp
// and import_draco.cpp learned to reject (or repair) them; now each is an ImportError naming the
// file, or, for the binary STL, a correct import.
// The importer fuzzer's first finding in Draco (1.1M runs, issue 12): a 78-byte edgebreaker
// stream declaring ~10^8 faces made Draco's decoder allocate 3.8 GB before reading any face.
// It is refused from its header now; the most compressible real mesh, a perfect grid quantized
// at compression level 10, still imports (13.6 faces a byte here, 39 at 1000 x 1000; the bound is
// 256).
TEST(ImportFuzzFindings, DracoCompressionBombRefusedDenseGridKept) {
  const std::string bomb_base64 = "RFJBQ08BLwEBEAEBAP8HAAAAAAcHBwcHBwcHBwcHBwcHCAcHBwcHBwj8AQgICAgIBgYGBgYGBgYGMAEGBgYGBgYGBgABAQAJIQMAAIwl";
  std::vector<char> bomb;
  uint32_t acc = 0;
  int bits = 0;
  for (char ch : bomb_base64) {
    const char* table = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    acc = acc << 6 | uint32_t(std::strchr(table, ch) - table);
    if ((bits += 6) >= 8) bomb.push_back(char(acc >> (bits -= 8) & 0xFF));
  }
  ASSERT_EQ(bomb.size(), 78u);
  write_bytes(tmp("bomb.drc"), bomb);
  expect_error(tmp("bomb.drc"), "compression bomb");

  const int n = 300;
  draco::Mesh grid;
  grid.set_num_points((n + 1) * (n + 1));
  draco::GeometryAttribute pos;
  pos.Init(draco::GeometryAttribute::POSITION, nullptr, 3, draco::DT_FLOAT32, false, sizeof(float) * 3, 0);
  const int id = grid.AddAttribute(pos, true, (n + 1) * (n + 1));
  for (int j = 0, k = 0; j <= n; ++j)
    for (int i = 0; i <= n; ++i, ++k) {
      const float p[3] = {float(i), float(j), 0.0f};
      grid.attribute(id)->SetAttributeValue(draco::AttributeValueIndex(k), p);
    }
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i) {
      const uint32_t a = j * (n + 1) + i, b = a + 1, c = a + n + 1, d = c + 1;
      grid.AddFace({draco::PointIndex(a), draco::PointIndex(b), draco::PointIndex(d)});
      grid.AddFace({draco::PointIndex(a), draco::PointIndex(d), draco::PointIndex(c)});
    }
  draco::Encoder encoder;
  encoder.SetSpeedOptions(0, 0);  // compression level 10
  encoder.SetAttributeQuantization(draco::GeometryAttribute::POSITION, 11);
  draco::EncoderBuffer buffer;
  ASSERT_TRUE(encoder.EncodeMeshToBuffer(grid, &buffer).ok());
  EXPECT_GT(double(2 * n * n) / double(buffer.size()), 10.0) << "a dense stream: 13.6 faces a byte here";
  write_bytes(tmp("dense_grid.drc"), std::vector<char>(buffer.data(), buffer.data() + buffer.size()));
  EXPECT_EQ(import_mesh(tmp("dense_grid.drc")).triangles.size(), size_t(2 * n * n));
}

TEST(ImportFuzzFindings, Regressions) {
  // OBJ: an empty vertex field made OpenMesh's reader assert (abort); a non-number made it read
  // an uninitialised index.
  expect_text_error("fuzz_empty_vertex.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\nf /1 2 3\n",
                    "does not start with a vertex index");
  expect_text_error("fuzz_word_vertex.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf x/1 2 3\n",
                    "does not start with a vertex index");
  write_text(tmp("fuzz_comment.obj"), "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1/1/1 2//1 3 # ok\n");
  EXPECT_EQ(import_mesh(tmp("fuzz_comment.obj")).triangles.size(), 1u);

  // PLY header: a missing count, a property before any element, a non-numeric version; each
  // left OpenMesh's header loop spinning forever on a failed stream (or indexing an empty vector).
  const std::string body = "0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n";
  expect_text_error("fuzz_no_count.ply", "ply\nformat ascii 1.0\nelement vertex\nend_header\n" + body,
                    "malformed PLY element count");
  expect_text_error("fuzz_orphan_property.ply",
                    "ply\nformat ascii 1.0\nproperty float x\nelement vertex 3\nend_header\n" + body,
                    "before any element");
  expect_text_error("fuzz_version.ply", "ply\nformat ascii nan\nend_header\n", "format version");
  // PLY body: a face list of 4e9 indices (ASCII "-1" or binary int count) was an allocation bomb.
  const std::string header =
      "element vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
      "element face 1\nproperty list int int vertex_indices\nend_header\n";
  expect_text_error("fuzz_face_list.ply", "ply\nformat ascii 1.0\n" + header + "0 0 0\n1 0 0\n0 1 0\n-1 0 1 2\n",
                    "more than the rest of the file holds");
  {
    const std::string h = "ply\nformat binary_little_endian 1.0\n" + header;
    std::vector<char> b(h.begin(), h.end());
    for (int i = 0; i < 9; ++i) append(b, float(i == 3 || i == 7));
    append(b, int32_t{-1});
    for (int32_t v : {0, 1, 2}) append(b, v);
    write_bytes(tmp("fuzz_face_list_binary.ply"), b);
    expect_error(tmp("fuzz_face_list_binary.ply"), "more than the file holds");
  }

  // OFF: a face vertex count that overflows (or is 4e9) made OpenMesh append 4e9 handles.
  expect_text_error("fuzz_face_count.off", "OFF\n3 2 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n55555555555555555555 0 1 2\n",
                    "no vertex count");
  expect_text_error("fuzz_face_count2.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n4294967295 0 1 2\n",
                    "more than the rest of the file holds");
  {
    std::vector<char> b;
    const std::string h = "OFF BINARY\n";
    b.insert(b.end(), h.begin(), h.end());
    for (uint32_t v : {3u, 1u, 0u}) append(b, v);
    for (int i = 0; i < 9; ++i) append(b, float(i == 3 || i == 7));
    for (uint32_t v : {0xFFFFFFFFu, 0u, 1u, 2u}) append(b, v);
    write_bytes(tmp("fuzz_face_count_binary.off"), b);
    expect_error(tmp("fuzz_face_count_binary.off"), "more than the file holds");
  }

  // Binary STL whose 80-byte header starts with "solid ": Draco's reader refused it as ASCII.
  RefMesh tri;
  tri.positions = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}};
  tri.triangles = {{0, 1, 2}};
  write_stl(tmp("fuzz_solid_header.stl"), tri, true);
  {
    std::ifstream in(tmp("fuzz_solid_header.stl"), std::ios::binary);
    std::vector<char> b((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    std::memcpy(b.data(), "solid binary", 12);
    write_bytes(tmp("fuzz_solid_header.stl"), b);
  }
  SourceMesh stl;
  ASSERT_NO_THROW(stl = import_mesh(tmp("fuzz_solid_header.stl")));
  EXPECT_EQ(stl.triangles.size(), 1u);
}

}  // namespace
