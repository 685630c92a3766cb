// golden_vectors_test.cpp - the committed vectors of spec/vectors/, read by the C++ runtime.
//
// python/test_qbvh16_reader.py checks them with the second reader; this checks them with the
// first, so that a change to the C++ loader, decode or traversal that alters any committed
// answer fails here too: every NAME.qbvh16 loads, its header and sections are what
// NAME.expected.json states, and its NAME.rays.npy trace to NAME.hits.npy bit for bit. An
// instanced scene (format 1.5, scene.instances) is traced into InstanceHit records (its hits
// name their instance: NAME.hits.npy has the instance field) and its objects are checked too.
//
// QBVH16_VECTORS_DIR in the environment points the test at another copy of the folder (to show
// that a damaged expected file fails it); the default is the source tree's spec/vectors.
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <utility>
#include <vector>

#include <nlohmann/json.hpp>

#include "qbvh16/detail/file_check.h"
#include "qbvh16/npy.h"
#include "qbvh16/scene.h"

namespace qbvh16 {
namespace {

namespace fs = std::filesystem;

fs::path vectors_dir() {
  const char* env = std::getenv("QBVH16_VECTORS_DIR");
  return env && *env ? fs::path(env) : fs::path(QBVH16_VECTORS);
}

// The vector names (NAME of NAME.qbvh16), sorted.
std::vector<std::string> vector_names() {
  std::vector<std::string> names;
  for (const fs::directory_entry& e : fs::directory_iterator(vectors_dir()))
    if (e.path().extension() == ".qbvh16") names.push_back(e.path().stem().string());
  std::sort(names.begin(), names.end());
  return names;
}

std::vector<uint8_t> read_bytes(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error(path.string() + ": cannot open");
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

uint32_t float_bits(float f) {
  uint32_t b;
  std::memcpy(&b, &f, 4);
  return b;
}

std::string hit_text(const Hit& h) {
  char s[160];
  std::snprintf(s, sizeof s, "t=%a u=%a v=%a prim=%u", double(h.t), double(h.u), double(h.v), h.prim);
  return s;
}

std::string hit_text(const InstanceHit& h) {
  char s[180];
  std::snprintf(s, sizeof s, "t=%a u=%a v=%a prim=%u instance=%u", double(h.t), double(h.u), double(h.v), h.prim,
                h.instance);
  return s;
}

const char* mode_name(uint32_t feature_flags) {
  return (feature_flags & kFeatureInstances)    ? "instanced"
         : (feature_flags & kFeatureWatertight) ? "watertight"
         : (feature_flags & kFeatureQuantized)  ? "paper"
                                                : "float";
}

// An instanced scene's objects as one-level scenes of their own: their bytes in ObjectFiles,
// where ObjectTable says (object k is object(k) of the scene).
std::vector<Scene> object_scenes(const Scene& scene, const std::string& name) {
  std::vector<Scene> out;
  for (const SectionInfo& s : scene.sections()) {
    if (s.entry.type != uint32_t(SectionType::ObjectTable)) continue;
    std::vector<ObjectEntry> entries(size_t(s.entry.size / sizeof(ObjectEntry)));
    std::memcpy(entries.data(), scene.file_bytes() + s.entry.offset, entries.size() * sizeof(ObjectEntry));
    out.reserve(entries.size());
    for (size_t k = 0; k < entries.size(); ++k)
      out.push_back(Scene::from_bytes(scene.file_bytes() + entries[k].offset, entries[k].size,
                                      name + " object " + std::to_string(k)));
  }
  return out;
}

// Per instance, the first instance of the same object and the same transforms, bit for bit:
// their hits tie, and the closest hit names the first (spec 8.9).
std::vector<uint32_t> first_of_identical(const Scene& scene) {
  std::vector<uint32_t> first(scene.instance_count());
  for (uint32_t i = 0; i < scene.instance_count(); ++i) {
    first[i] = i;
    const InstanceRecord& a = scene.instance(i);
    for (uint32_t j = 0; j < i; ++j) {
      const InstanceRecord& b = scene.instance(j);
      if (a.object == b.object && std::memcmp(a.to_world, b.to_world, sizeof a.to_world) == 0 &&
          std::memcmp(a.to_object, b.to_object, sizeof a.to_object) == 0) {
        first[i] = j;
        break;
      }
    }
  }
  return first;
}

double scene_diagonal(const FileHeader& hd) {
  double diag = 0;
  for (int k = 0; k < 3; ++k) diag += double(hd.scene_max[k] - hd.scene_min[k]) * (hd.scene_max[k] - hd.scene_min[k]);
  return std::sqrt(diag);
}

class GoldenVector : public ::testing::TestWithParam<std::string> {
 protected:
  fs::path path(const char* suffix) const { return vectors_dir() / (GetParam() + suffix); }
};

TEST(GoldenVectors, SetIsPresent) {
  const std::vector<std::string> names = vector_names();
  EXPECT_GE(names.size(), 16u);
  for (const std::string& n : names)
    for (const char* suffix : {".expected.json", ".rays.npy", ".hits.npy"})
      EXPECT_TRUE(fs::exists(vectors_dir() / (n + suffix))) << n << suffix << " is missing";
}

// The header facts and the section table of `qbvh16 info --json`, as the file was committed.
TEST_P(GoldenVector, HeaderAndSectionsMatchExpected) {
  const Scene scene = Scene::load(path(".qbvh16").string());
  const std::vector<uint8_t> text = read_bytes(path(".expected.json"));
  const nlohmann::json e = nlohmann::json::parse(text.begin(), text.end());
  const FileHeader& h = scene.header();
  const char* mode = mode_name(h.feature_flags);
  EXPECT_EQ(e.at("file").get<std::string>(), GetParam() + ".qbvh16");
  EXPECT_EQ(e.at("version").get<std::string>(),
            std::to_string(h.version_major) + "." + std::to_string(h.version_minor));
  EXPECT_EQ(e.at("mode").get<std::string>(), mode);
  EXPECT_EQ(e.at("bytes_total").get<uint64_t>(), scene.file_size());
  EXPECT_EQ(e.at("triangles").get<uint64_t>(), h.triangle_count);
  EXPECT_EQ(e.at("primitives").get<uint64_t>(), h.primitive_count);
  const bool wide = (h.feature_flags & kFeatureWideNodes) != 0;
  EXPECT_EQ(e.at("tree").get<std::string>(), wide ? "wide" : "pairs");
  EXPECT_EQ(e.at(wide ? "wide_nodes" : "node_pairs").get<uint64_t>(), h.node_pair_count);
  EXPECT_EQ(e.at("leaves").get<uint64_t>(), h.leaf_count);
  EXPECT_EQ(e.at("max_leaf_primitives").get<uint64_t>(), h.max_leaf_primitives);
  EXPECT_EQ(e.at("tree_depth").get<uint64_t>(), h.tree_depth);
  EXPECT_EQ(e.at("bytes_per_triangle").get<double>(), double(scene.file_size()) / double(h.triangle_count));
  // float32 header values, bitwise: the JSON double is the float32 widened, so it narrows back.
  for (int k = 0; k < 3; ++k) {
    EXPECT_EQ(float_bits(e.at("scene_min").at(k).get<float>()), float_bits(h.scene_min[k])) << "scene_min " << k;
    EXPECT_EQ(float_bits(e.at("scene_max").at(k).get<float>()), float_bits(h.scene_max[k])) << "scene_max " << k;
  }
  ASSERT_EQ(e.contains("box_grid_step"), bool(h.feature_flags & kFeatureQuantized));
  if (h.feature_flags & kFeatureQuantized) {
    EXPECT_EQ(float_bits(e.at("box_grid_step").get<float>()), float_bits(h.box_grid_step));
    for (int k = 0; k < 3; ++k)
      EXPECT_EQ(float_bits(e.at("box_grid_origin").at(k).get<float>()), float_bits(h.box_grid_origin[k]));
  }
  const SceneView& v = scene.view();
  ASSERT_EQ(e.contains("frame"), v.framed);
  if (v.framed) {
    EXPECT_EQ(e.at("frame").at("exponent").get<int>(), std::ilogb(v.frame_to_world));
    for (int k = 0; k < 3; ++k) EXPECT_EQ(e.at("frame").at("origin").at(k).get<double>(), v.frame_origin[k]);
  }
  const nlohmann::json& sections = e.at("sections");
  ASSERT_EQ(sections.size(), scene.sections().size());
  for (size_t i = 0; i < sections.size(); ++i) {
    const SectionEntry& s = scene.sections()[i].entry;
    SCOPED_TRACE("section " + std::to_string(i));
    EXPECT_EQ(sections[i].at("type").get<std::string>(), section_type_name(s.type));
    EXPECT_EQ(sections[i].at("purpose").get<std::string>(), section_purpose(s.type));
    EXPECT_EQ(sections[i].at("required").get<bool>(), bool(s.flags & kSectionRequired));
    EXPECT_EQ(sections[i].at("offset").get<uint64_t>(), s.offset);
    EXPECT_EQ(sections[i].at("size").get<uint64_t>(), s.size);
  }
  const std::string meta = scene.metadata();
  ASSERT_EQ(e.contains("metadata"), !meta.empty());
  if (!meta.empty()) {
    EXPECT_EQ(e.at("metadata"), nlohmann::json::parse(meta));
  }
  // An instanced scene (1.5): its instances, and each object's facts.
  ASSERT_EQ(e.contains("instances"), scene.instanced());
  if (!scene.instanced()) return;
  EXPECT_EQ(e.at("instances").get<uint64_t>(), scene.instance_count());
  const nlohmann::json& objects = e.at("objects");
  ASSERT_EQ(objects.size(), scene.object_count());
  uint64_t object_bytes = 0;
  for (uint32_t k = 0; k < scene.object_count(); ++k) {
    SCOPED_TRACE("object " + std::to_string(k));
    const FileHeader& oh = scene.object(k).header;
    uint32_t uses = 0;
    for (uint32_t i = 0; i < scene.instance_count(); ++i) uses += scene.instance(i).object == k;
    EXPECT_EQ(objects[k].at("mode").get<std::string>(), mode_name(oh.feature_flags));
    EXPECT_EQ(objects[k].at("version").get<std::string>(),
              std::to_string(oh.version_major) + "." + std::to_string(oh.version_minor));
    EXPECT_EQ(objects[k].at("tree").get<std::string>(), (oh.feature_flags & kFeatureWideNodes) ? "wide" : "pairs");
    EXPECT_EQ(objects[k].at("triangles").get<uint64_t>(), oh.triangle_count);
    EXPECT_EQ(objects[k].at("bytes").get<uint64_t>(), oh.file_size);
    EXPECT_EQ(objects[k].at("instances").get<uint64_t>(), uses);
    object_bytes += oh.file_size;
  }
  EXPECT_EQ(e.at("object_bytes").get<uint64_t>(), object_bytes);
  EXPECT_EQ(e.at("bytes_per_instance").get<double>(),
            double(scene.file_size() - object_bytes) / double(scene.instance_count()));
}

// Closest hits of the committed rays, to the bit, through every entry point of the runtime.
TEST_P(GoldenVector, ClosestHitsMatchExpectedBitForBit) {
  const Scene scene = Scene::load(path(".qbvh16").string());
  const std::vector<Ray> rays = read_rays_npy(path(".rays.npy").string());
  if (scene.instanced()) {
    // InstanceHit records (spec 14): the instance of each hit too.
    const std::vector<InstanceHit> expected =
        parse_instance_hits_npy(read_bytes(path(".hits.npy")), path(".hits.npy").string());
    ASSERT_EQ(expected.size(), rays.size());
    ASSERT_FALSE(rays.empty());
    for (unsigned threads : {1u, 2u}) {
      std::vector<InstanceHit> hits(rays.size());
      scene.trace(rays.data(), hits.data(), rays.size(), false, threads);
      for (size_t i = 0; i < rays.size(); ++i)
        EXPECT_EQ(std::memcmp(&hits[i], &expected[i], sizeof(InstanceHit)), 0)
            << "ray " << i << " (" << threads << " threads): got " << hit_text(hits[i]) << ", committed "
            << hit_text(expected[i]);
    }
    // The Hit forms give the same hits without their instances.
    std::vector<Hit> plain(rays.size());
    scene.trace(rays.data(), plain.data(), rays.size(), false, 1);
    for (size_t i = 0; i < rays.size(); ++i) {
      const InstanceHit h = scene.intersect_instance(rays[i]);
      EXPECT_EQ(std::memcmp(&h, &expected[i], sizeof(InstanceHit)), 0)
          << "ray " << i << " (intersect_instance): got " << hit_text(h) << ", committed " << hit_text(expected[i]);
      const Hit p = scene.intersect(rays[i]);
      EXPECT_EQ(std::memcmp(&p, &plain[i], sizeof(Hit)), 0) << "ray " << i << " (intersect)";
      EXPECT_EQ(std::memcmp(&p, &expected[i], sizeof(Hit)), 0)
          << "ray " << i << " (intersect): got " << hit_text(p) << ", committed " << hit_text(expected[i]);
    }
    // Rays are aimed at each present hit id of each instance's object in turn, instances in
    // order (spec/vectors/README.md): the committed hits name them, an instance repeated
    // exactly answering as the first of its kind (the instance-index tie rule).
    const std::vector<Scene> objects = object_scenes(scene, GetParam());
    ASSERT_EQ(objects.size(), scene.object_count());
    const std::vector<uint32_t> first = first_of_identical(scene);
    std::vector<std::pair<uint32_t, uint32_t>> aimed;
    for (uint32_t i = 0; i < scene.instance_count(); ++i) {
      const Scene& o = objects.at(scene.instance(i).object);
      for (uint64_t id = 0; id < o.id_count(); ++id)
        if (!o.is_absent(uint32_t(id))) aimed.emplace_back(first[i], uint32_t(id));
    }
    ASSERT_EQ(aimed.size(), expected.size());
    for (size_t i = 0; i < expected.size(); ++i) {
      EXPECT_EQ(expected[i].instance, aimed[i].first) << "ray " << i;
      EXPECT_EQ(expected[i].prim, aimed[i].second) << "ray " << i;
    }
    return;
  }
  const std::vector<Hit> expected = parse_hits_npy(read_bytes(path(".hits.npy")), path(".hits.npy").string());
  ASSERT_EQ(expected.size(), rays.size());
  ASSERT_FALSE(rays.empty());
  for (unsigned threads : {1u, 2u}) {
    std::vector<Hit> hits(rays.size());
    scene.trace(rays.data(), hits.data(), rays.size(), false, threads);
    for (size_t i = 0; i < rays.size(); ++i)
      EXPECT_EQ(std::memcmp(&hits[i], &expected[i], sizeof(Hit)), 0)
          << "ray " << i << " (" << threads << " threads): got " << hit_text(hits[i]) << ", committed "
          << hit_text(expected[i]);
  }
  for (size_t i = 0; i < rays.size(); ++i) {
    const Hit h = scene.intersect(rays[i]);
    EXPECT_EQ(std::memcmp(&h, &expected[i], sizeof(Hit)), 0)
        << "ray " << i << " (intersect): got " << hit_text(h) << ", committed " << hit_text(expected[i]);
  }
  // Ray i is aimed at the i-th present hit id (spec/vectors/README.md): the committed hits
  // name them in order, and no absent id.
  std::vector<uint32_t> present;
  for (uint64_t id = 0; id < scene.id_count(); ++id)
    if (!scene.is_absent(uint32_t(id))) present.push_back(uint32_t(id));
  ASSERT_EQ(present.size(), expected.size());
  for (size_t i = 0; i < expected.size(); ++i) EXPECT_EQ(expected[i].prim, present[i]) << "ray " << i;
}

// No any-hit answers are committed: any-hit finds a hit, within the ray, for every ray whose
// closest hit the files record (each aimed ray hits).
TEST_P(GoldenVector, AnyHitAgreesWithExpected) {
  const Scene scene = Scene::load(path(".qbvh16").string());
  const std::vector<Ray> rays = read_rays_npy(path(".rays.npy").string());
  if (scene.instanced()) {
    const std::vector<InstanceHit> expected =
        parse_instance_hits_npy(read_bytes(path(".hits.npy")), path(".hits.npy").string());
    ASSERT_EQ(expected.size(), rays.size());
    const std::vector<Scene> objects = object_scenes(scene, GetParam());
    std::vector<InstanceHit> hits(rays.size());
    scene.trace(rays.data(), hits.data(), rays.size(), true, 1);
    std::vector<Hit> plain(rays.size());
    scene.trace(rays.data(), plain.data(), rays.size(), true, 2);
    for (size_t i = 0; i < rays.size(); ++i) {
      const InstanceHit h = scene.occluded_instance(rays[i]);
      EXPECT_EQ(std::memcmp(&h, &hits[i], sizeof(InstanceHit)), 0)
          << "ray " << i << ": occluded_instance() and trace() differ";
      const Hit p = scene.occluded(rays[i]);
      EXPECT_EQ(std::memcmp(&p, &h, sizeof(Hit)), 0) << "ray " << i << ": occluded() and occluded_instance() differ";
      EXPECT_EQ(std::memcmp(&plain[i], &h, sizeof(Hit)), 0) << "ray " << i << ": trace(Hit) and trace(InstanceHit) differ";
      ASSERT_EQ(h.prim == kInvalidId, expected[i].prim == kInvalidId) << "ray " << i << ": " << hit_text(h);
      ASSERT_EQ(h.instance == kInvalidId, h.prim == kInvalidId) << "ray " << i << ": " << hit_text(h);
      if (h.prim == kInvalidId) continue;
      ASSERT_LT(h.instance, scene.instance_count()) << "ray " << i;
      EXPECT_FALSE(objects.at(scene.instance(h.instance).object).is_absent(h.prim)) << "ray " << i;
      EXPECT_GE(h.t, rays[i].tmin) << "ray " << i;
      EXPECT_LE(h.t, rays[i].tmax) << "ray " << i;
      EXPECT_GE(h.t, expected[i].t) << "ray " << i << ": an any-hit nearer than the closest hit";
    }
    return;
  }
  const std::vector<Hit> expected = parse_hits_npy(read_bytes(path(".hits.npy")), path(".hits.npy").string());
  ASSERT_EQ(expected.size(), rays.size());
  std::vector<Hit> hits(rays.size());
  scene.trace(rays.data(), hits.data(), rays.size(), true, 1);
  for (size_t i = 0; i < rays.size(); ++i) {
    const Hit h = scene.occluded(rays[i]);
    EXPECT_EQ(std::memcmp(&h, &hits[i], sizeof(Hit)), 0) << "ray " << i << ": occluded() and trace() differ";
    ASSERT_EQ(h.prim == kInvalidId, expected[i].prim == kInvalidId) << "ray " << i << ": " << hit_text(h);
    if (h.prim == kInvalidId) continue;
    EXPECT_FALSE(scene.is_absent(h.prim)) << "ray " << i;
    EXPECT_GE(h.t, rays[i].tmin) << "ray " << i;
    EXPECT_LE(h.t, rays[i].tmax) << "ray " << i;
    EXPECT_GE(h.t, expected[i].t) << "ray " << i << ": an any-hit nearer than the closest hit";
  }
}

// Every committed hit lies on the runtime's decoded triangle of its id, at its (u, v): the
// decode the hits were made with is the decode of this runtime.
TEST_P(GoldenVector, HitsLieOnDecodedTriangles) {
  const Scene scene = Scene::load(path(".qbvh16").string());
  const std::vector<Ray> rays = read_rays_npy(path(".rays.npy").string());
  if (scene.instanced()) {
    // The triangle of the hit's instance: its object's decode placed by the instance (double).
    const std::vector<InstanceHit> expected =
        parse_instance_hits_npy(read_bytes(path(".hits.npy")), path(".hits.npy").string());
    ASSERT_EQ(expected.size(), rays.size());
    const double diag = scene_diagonal(scene.header());
    for (size_t i = 0; i < rays.size(); ++i) {
      const InstanceHit& h = expected[i];
      ASSERT_NE(h.prim, kInvalidId) << "ray " << i << " missed";
      const std::array<std::array<double, 3>, 3> p = scene.world_triangle(h.instance, h.prim);
      for (int k = 0; k < 3; ++k) {
        const double on_triangle =
            (1 - double(h.u) - double(h.v)) * p[0][k] + double(h.u) * p[1][k] + double(h.v) * p[2][k];
        const double on_ray = double(rays[i].org[k]) + double(h.t) * double(rays[i].dir[k]);
        EXPECT_LT(std::abs(on_triangle - on_ray), 1e-5 * diag) << "ray " << i << " axis " << k;
      }
    }
    return;
  }
  const std::vector<Hit> expected = parse_hits_npy(read_bytes(path(".hits.npy")), path(".hits.npy").string());
  ASSERT_EQ(expected.size(), rays.size());
  const double diag = scene_diagonal(scene.header());
  for (size_t i = 0; i < rays.size(); ++i) {
    const Hit& h = expected[i];
    ASSERT_NE(h.prim, kInvalidId) << "ray " << i << " missed";
    const Triangle tri = scene.triangle(h.prim);
    std::array<double, 3> p[3];
    for (int c = 0; c < 3; ++c) p[c] = scene.to_world(tri.p[c]);
    for (int k = 0; k < 3; ++k) {
      const double on_triangle =
          (1 - double(h.u) - double(h.v)) * p[0][k] + double(h.u) * p[1][k] + double(h.v) * p[2][k];
      const double on_ray = double(rays[i].org[k]) + double(h.t) * double(rays[i].dir[k]);
      EXPECT_LT(std::abs(on_triangle - on_ray), 1e-5 * diag) << "ray " << i << " axis " << k;
    }
  }
}

std::string test_name(const ::testing::TestParamInfo<std::string>& info) {
  std::string s = info.param;
  for (char& c : s)
    if (!std::isalnum(static_cast<unsigned char>(c))) c = '_';
  return s;
}

INSTANTIATE_TEST_SUITE_P(SpecVectors, GoldenVector, ::testing::ValuesIn(vector_names()), test_name);

}  // namespace
}  // namespace qbvh16
