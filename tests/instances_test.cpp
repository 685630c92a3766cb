// instances_test.cpp - instanced scenes (format 1.5): `link`, the reader checks, the two-level
// traversal against its definition, the validator, and the program's files.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>

#include "import_writers.h"
#include "link.h"
#include "qbvh16/detail/instance_traversal.h"
#include "qbvh16/npy.h"
#include "rays.h"
#include "test_util.h"
#include "validate.h"

namespace qbvh16::test {
namespace {

using compiler::LinkError;
using compiler::LinkInstance;

std::vector<uint8_t> compile_file(const std::string& mesh, compiler::Mode mode,
                                  compiler::LeafLayout leaves = compiler::LeafLayout::Quads,
                                  compiler::FramePolicy frame = compiler::FramePolicy::Auto) {
  compiler::CompileOptions o;
  o.mode = mode;
  o.leaves = leaves;
  o.frame = frame;
  o.threads = 2;
  o.source_name = mesh;
  const compiler::SourceMesh source = compiler::import_mesh(cgal_mesh(mesh));
  return compiler::compile_mesh(source, o, nullptr);
}

// A row-major 3x4 map: uniform scale s, a rotation by `angle` about the axis (x, y, z), a
// translation, and optionally a mirror in x.
LinkInstance placed(uint32_t object, double s, double angle, const double axis[3], const double t[3],
                    bool mirror = false, uint32_t id = 0) {
  const double n = std::sqrt(axis[0] * axis[0] + axis[1] * axis[1] + axis[2] * axis[2]);
  const double x = axis[0] / n, y = axis[1] / n, z = axis[2] / n, c = std::cos(angle), si = std::sin(angle);
  const double r[3][3] = {{c + x * x * (1 - c), x * y * (1 - c) - z * si, x * z * (1 - c) + y * si},
                          {y * x * (1 - c) + z * si, c + y * y * (1 - c), y * z * (1 - c) - x * si},
                          {z * x * (1 - c) - y * si, z * y * (1 - c) + x * si, c + z * z * (1 - c)}};
  LinkInstance inst;
  inst.object = object;
  inst.user_id = id;
  for (int row = 0; row < 3; ++row) {
    for (int col = 0; col < 3; ++col) inst.to_world[row][col] = s * r[row][col] * (mirror && col == 0 ? -1 : 1);
    inst.to_world[row][3] = t[row];
  }
  return inst;
}

// Four objects of every kind of file: watertight wide quads (the default), clusters, float
// pairs, and a paper-mode file stored in a scene frame; placed nine times, some overlapping,
// one mirrored, one squashed.
struct Fixture {
  std::vector<std::vector<uint8_t>> objects;
  std::vector<LinkInstance> instances;
  std::vector<uint8_t> bytes;
};

const Fixture& fixture() {
  static const Fixture f = [] {
    Fixture f;
    f.objects.push_back(compile_file("bunny00.off", compiler::Mode::Watertight));
    f.objects.push_back(compile_file("armadillo.off", compiler::Mode::Watertight, compiler::LeafLayout::Clusters));
    f.objects.push_back(compile_file("fandisk.off", compiler::Mode::Float));
    f.objects.push_back(compile_file("elephant.off", compiler::Mode::Paper, compiler::LeafLayout::Quads,
                                     compiler::FramePolicy::Always));
    const double z[3] = {0, 0, 1}, d[3] = {1, 2, 3}, o[3] = {0, 0, 0};
    const double t[][3] = {{0, 0, 0}, {0.5, 0, 0}, {-0.6, 0.2, 0.1}, {0.1, 0.4, -0.3}, {0.3, -0.5, 0.2},
                           {0.05, 0.02, 0.01}, {-0.4, -0.4, 0.4}, {0.7, 0.6, -0.2}, {0, 0, 0}};
    f.instances.push_back(placed(0, 1.0, 0.0, z, o));
    f.instances.push_back(placed(1, 0.008, 0.7, d, t[1], false, 17));
    f.instances.push_back(placed(2, 0.25, 1.9, z, t[2]));
    f.instances.push_back(placed(3, 0.6, -0.4, d, t[3]));
    f.instances.push_back(placed(0, 0.9, 2.5, d, t[4], true));  // mirrored: a negative determinant
    f.instances.push_back(placed(0, 1.0, 0.01, z, t[5]));       // overlaps instance 0 almost exactly
    f.instances.push_back(placed(1, 0.005, 3.0, z, t[6]));
    LinkInstance squashed = placed(2, 0.3, 0.5, d, t[7]);
    for (int c = 0; c < 3; ++c) squashed.to_world[1][c] *= 0.1;  // not a similarity
    f.instances.push_back(squashed);
    f.instances.push_back(placed(0, 1.0, 0.0, z, o));  // instance 0 again: every tie is a tie
    f.bytes = compiler::link_scene_bytes(f.objects, f.instances);
    return f;
  }();
  return f;
}

const Scene& scene() {
  static const Scene s = Scene::from_bytes(fixture().bytes.data(), fixture().bytes.size(), "linked");
  return s;
}

const std::vector<Scene>& object_scenes() {
  static const std::vector<Scene> objects = [] {
    std::vector<Scene> v;
    for (const auto& b : fixture().objects) v.push_back(Scene::from_bytes(b.data(), b.size(), "object"));
    return v;
  }();
  return objects;
}

// The definition of a closest hit of an instanced scene: every instance's object traced alone
// on the ray moved into it (with the ray's own interval, not the traversal's shrinking one),
// the smallest (t, instance) kept. The instance tree may only prune, so the two-level
// traversal must agree with this to the bit.
InstanceHit by_every_instance(const Ray& ray) {
  InstanceHit best{kInfinity, 0, 0, kInvalidId, kInvalidId};
  for (uint32_t i = 0; i < scene().instance_count(); ++i) {
    const InstanceRecord& inst = scene().instance(i);
    const Hit h = object_scenes()[inst.object].intersect(instance_ray(inst, ray));
    if (h.prim != kInvalidId && (h.t < best.t || (h.t == best.t && i < best.instance)))
      best = InstanceHit{h.t, h.u, h.v, h.prim, i};
  }
  return best;
}

bool same_bits(const InstanceHit& a, const InstanceHit& b) { return std::memcmp(&a, &b, sizeof a) == 0; }

std::vector<Ray> test_rays(const std::string& kind, uint64_t count) {
  return tools::ray_set(scene(), kind, 80, 60, count, 7);
}

TEST(Instances, LinkedSceneLoadsWithItsObjectsAndInstances) {
  const Scene& s = scene();
  ASSERT_TRUE(s.instanced());
  EXPECT_EQ(s.header().version_minor, 5);
  EXPECT_EQ(s.header().feature_flags, uint32_t{kFeatureInstances});
  EXPECT_EQ(s.instance_count(), fixture().instances.size());
  EXPECT_EQ(s.object_count(), 4u);
  uint64_t triangles = 0;
  for (uint32_t i = 0; i < s.instance_count(); ++i) {
    EXPECT_EQ(s.instance(i).object, fixture().instances[i].object);
    EXPECT_EQ(s.instance(i).user_id, fixture().instances[i].user_id);
    triangles += s.object(s.instance(i).object).header.triangle_count;
  }
  EXPECT_EQ(s.header().triangle_count, triangles);
  // The objects are the compiled files, byte for byte, where ObjectTable says.
  for (uint32_t k = 0; k < s.object_count(); ++k) {
    const std::vector<uint8_t>& o = fixture().objects[k];
    ASSERT_EQ(s.object(k).header.file_size, o.size());
    EXPECT_FALSE(s.object(k).view.instanced);
    bool found = false;
    for (const SectionInfo& si : s.sections())
      if (si.entry.type == uint32_t(SectionType::ObjectTable)) {
        ObjectEntry e;
        std::memcpy(&e, s.file_bytes() + si.entry.offset + k * sizeof(ObjectEntry), sizeof e);
        EXPECT_EQ(e.offset % kSectionAlignment, 0u);
        EXPECT_EQ(std::memcmp(s.file_bytes() + e.offset, o.data(), o.size()), 0);
        found = true;
      }
    EXPECT_TRUE(found);
  }
  EXPECT_THROW(s.triangle(0), std::logic_error);
  EXPECT_THROW(s.instance(s.instance_count()), std::out_of_range);
}

TEST(Instances, ClosestHitIsTheBestOfEveryInstance) {
  for (const std::string kind : {"camera", "diffuse", "random"}) {
    const std::vector<Ray> rays = test_rays(kind, 3000);
    std::vector<InstanceHit> hits(rays.size());
    scene().trace(rays.data(), hits.data(), rays.size(), false, 2);
    uint64_t differ = 0, hit = 0;
    std::vector<uint64_t> per_instance(scene().instance_count(), 0);
    for (size_t i = 0; i < rays.size(); ++i) {
      const InstanceHit want = by_every_instance(rays[i]);
      differ += !same_bits(hits[i], want);
      if (want.prim != kInvalidId) {
        ++hit;
        ++per_instance[want.instance];
      }
    }
    EXPECT_EQ(differ, 0u) << kind;
    EXPECT_GT(hit, rays.size() / 20) << kind;  // the scene fills a small part of the camera's view
    if (kind == "camera") {
      // Most instances are seen; instance 8 repeats instance 0 exactly and so never wins a tie.
      int seen = 0;
      for (uint64_t n : per_instance) seen += n > 0;
      EXPECT_GE(seen, 6) << kind;
      EXPECT_EQ(per_instance[8], 0u);
    }
  }
}

TEST(Instances, AnyHitFindsAHitExactlyWhenThereIsOne) {
  const std::vector<Ray> rays = test_rays("shadow", 4000);
  std::vector<InstanceHit> any(rays.size());
  scene().trace(rays.data(), any.data(), rays.size(), true, 2);
  uint64_t blocked = 0;
  for (size_t i = 0; i < rays.size(); ++i) {
    const InstanceHit closest = by_every_instance(rays[i]);
    ASSERT_EQ(any[i].prim != kInvalidId, closest.prim != kInvalidId) << "ray " << i;
    if (any[i].prim == kInvalidId) continue;
    ++blocked;
    // A real hit of the instance it names: its object finds a hit there no farther away.
    const InstanceRecord& inst = scene().instance(any[i].instance);
    Ray r = instance_ray(inst, rays[i]);
    r.tmax = any[i].t;
    EXPECT_NE(object_scenes()[inst.object].intersect(r).prim, kInvalidId);
    EXPECT_GE(any[i].t, closest.t);
  }
  EXPECT_GT(blocked, rays.size() / 20);
}

TEST(Instances, OneIdentityInstanceAnswersAsItsObject) {
  for (size_t k = 0; k < fixture().objects.size(); ++k) {
    const std::vector<uint8_t> linked = compiler::link_scene_bytes({fixture().objects[k]}, {LinkInstance{}});
    const Scene one = Scene::from_bytes(linked.data(), linked.size(), "one");
    const Scene& object = object_scenes()[k];
    const std::vector<Ray> rays = tools::ray_set(object, "diffuse", 64, 48, 3000, 3);
    uint64_t differ = 0;
    for (const Ray& r : rays) {
      const InstanceHit h = one.intersect_instance(r);
      const Hit want = object.intersect(r);
      differ += !test::same_bits(Hit{h.t, h.u, h.v, h.prim}, want) ||
                h.instance != (want.prim == kInvalidId ? kInvalidId : 0u);
    }
    EXPECT_EQ(differ, 0u) << "object " << k;
  }
}

// The one-level trace handed an instanced scene's view (an app's mistake: it holds only the
// instance tree) answers every ray with a miss instead of reading primitives it does not have,
// while the same rays hit through the two-level traversal.
TEST(Instances, TheOneLevelTraceOfAnInstancedViewIsAMiss) {
  ASSERT_TRUE(scene().view().instanced);
  uint64_t hits = 0, found = 0;
  for (const Ray& r : test_rays("camera", 2000)) {
    for (bool any_hit : {false, true}) {
      const Hit h = qbvh16::trace(scene().view(), r, any_hit);
      hits += h.prim != kInvalidId || h.t != kInfinity;
    }
    found += scene().intersect_instance(r).prim != kInvalidId;
  }
  EXPECT_EQ(hits, 0u);
  EXPECT_GT(found, 200u);  // the rays do hit the scene
}

TEST(Instances, ARayTheTransformOverflowsMisses) {
  // The bunny at 1e-30 of its size: to_object scales by 1e30, so a direction of 1e10 overflows.
  LinkInstance tiny;
  for (int a = 0; a < 3; ++a) tiny.to_world[a][a] = 1e-30;
  const std::vector<uint8_t> b = compiler::link_scene_bytes({fixture().objects[0]}, {tiny});
  const Scene s = Scene::from_bytes(b.data(), b.size(), "tiny");
  const FileHeader& h = object_scenes()[0].header();
  Ray r{};
  for (int a = 0; a < 3; ++a) r.org[a] = float(1e-30 * 0.5 * (h.scene_min[a] + h.scene_max[a]));
  r.org[2] = float(1e-30 * (h.scene_min[2] - 1.0));
  r.dir[2] = 1.0f;
  r.tmax = kInfinity;
  const InstanceHit near = s.intersect_instance(r);
  ASSERT_NE(near.prim, kInvalidId);  // the same ray, at a scale the map keeps finite, hits
  r.dir[2] = 1e10f;
  const InstanceHit far = s.intersect_instance(r);
  EXPECT_EQ(far.prim, kInvalidId);
  EXPECT_EQ(far.instance, kInvalidId);
  EXPECT_EQ(instance_ray(s.instance(0), r).dir[2], 0.0f);  // a defined miss (spec 7.8)
}

TEST(Instances, HitsDoNotDependOnThreadsAndTheHitFormAgrees) {
  const std::vector<Ray> rays = test_rays("diffuse", 20000);
  std::vector<InstanceHit> one(rays.size()), three(rays.size());
  std::vector<Hit> plain(rays.size());
  scene().trace(rays.data(), one.data(), rays.size(), false, 1);
  scene().trace(rays.data(), three.data(), rays.size(), false, 3);
  scene().trace(rays.data(), plain.data(), rays.size(), false, 2);
  ASSERT_EQ(std::memcmp(one.data(), three.data(), one.size() * sizeof(InstanceHit)), 0);
  for (size_t i = 0; i < rays.size(); ++i) {
    ASSERT_TRUE(test::same_bits(plain[i], Hit{one[i].t, one[i].u, one[i].v, one[i].prim})) << i;
    ASSERT_TRUE(same_bits(scene().intersect_instance(rays[i]), one[i])) << i;
  }
}

TEST(Instances, WorldTrianglesAreTheObjectsMovedByTheInstances) {
  const Scene& s = scene();
  const std::vector<Ray> rays = test_rays("camera", 0);
  for (size_t i = 0; i < rays.size(); i += 7) {
    const InstanceHit h = s.intersect_instance(rays[i]);
    if (h.prim == kInvalidId) continue;
    // The hit point from the ray and from the world triangle's barycentrics agree closely.
    const auto w = s.world_triangle(h.instance, h.prim);
    for (int a = 0; a < 3; ++a) {
      const double from_ray = double(rays[i].org[a]) + double(h.t) * double(rays[i].dir[a]);
      const double from_triangle = (1.0 - h.u - h.v) * w[0][a] + h.u * w[1][a] + h.v * w[2][a];
      EXPECT_NEAR(from_ray, from_triangle, 1e-4) << "ray " << i << " axis " << a;
    }
    EXPECT_EQ(s.material(h.instance, h.prim), 0u);
  }
}

TEST(Instances, LinkIsDeterministicWhateverTheThreads) {
  compiler::LinkOptions one, four;
  one.threads = 1;
  four.threads = 4;
  std::vector<LinkInstance> many;
  for (uint32_t i = 0; i < 3000; ++i) {
    const double axis[3] = {1, double(i % 7), 2}, t[3] = {double(i % 17), double(i / 17 % 13), double(i / 221)};
    many.push_back(placed(i % 4 == 3 ? 0 : i % 4, i % 4 == 1 ? 0.01 : 1.0, 0.37 * i, axis, t, false, 9000 + i));
  }
  const auto a = compiler::link_scene_bytes(fixture().objects, many, one);
  const auto b = compiler::link_scene_bytes(fixture().objects, many, four);
  EXPECT_EQ(a, b);
  const validate::Report r = validate::validate_bytes(FileBuffer::copy(a.data(), a.size()).data(), a.size(), "many");
  EXPECT_TRUE(r.valid()) << (r.failures.empty() ? "" : r.failures.front());
  EXPECT_GE(r.primitives_reached, 3000u);  // the instances, and the objects' primitives
  const Scene s = Scene::from_bytes(a.data(), a.size(), "many");
  EXPECT_EQ(s.instance_count(), 3000u);
  EXPECT_EQ(s.instance(2999).user_id, 9000u + 2999u);
}

TEST(Instances, ValidatorProvesTheLinkedSceneAndCatchesABadBox) {
  std::vector<uint8_t> b = fixture().bytes;
  const validate::Report good = validate::validate_bytes(FileBuffer::copy(b.data(), b.size()).data(), b.size(), "ok");
  ASSERT_TRUE(good.valid()) << good.failures.front();
  EXPECT_GT(good.vertices_checked, 100000u);
  // Shrink one instance's leaf box: still a well-formed file, but no longer conservative.
  const SectionEntry tree = section_entry(b, SectionType::NodePairsF32);
  const FileHeader h = header_of(b);
  bool shrunk = false;
  for (uint32_t p = 0; p < h.node_pair_count && !shrunk; ++p) {
    NodePairF32 pair = read_at<NodePairF32>(b, tree.offset + p * sizeof(NodePairF32));
    for (int c = 0; c < 2 && !shrunk; ++c)
      if (pair.info[c] != kEmptyNode && (pair.info[c] & kLeafBit)) {
        pair.box[c].hi[0] = 0.5f * (pair.box[c].lo[0] + pair.box[c].hi[0]);
        write_at(b, tree.offset + p * sizeof(NodePairF32), pair);
        shrunk = true;
      }
  }
  ASSERT_TRUE(shrunk);
  refresh_checksums(b);
  const validate::Report bad = validate::validate_bytes(FileBuffer::copy(b.data(), b.size()).data(), b.size(), "bad");
  EXPECT_TRUE(bad.usable);
  EXPECT_FALSE(bad.valid());
  bool named = false;
  for (const std::string& f : bad.failures) named = named || f.find("does not hold its object") != std::string::npos;
  EXPECT_TRUE(named);
}

// A planted fault must fail the reader's checks with a message that says what is wrong.
void expect_refused(std::vector<uint8_t> b, const std::string& words, bool refresh = true) {
  if (refresh) refresh_checksums(b);
  const FileCheck c = check_bytes(b);
  ASSERT_FALSE(c.ok()) << "accepted; expected: " << words;
  bool named = false;
  for (const std::string& p : c.problems) named = named || p.find(words) != std::string::npos;
  EXPECT_TRUE(named) << "first problem: " << c.problems.front() << "; expected: " << words;
}

TEST(Instances, ReaderRefusesDamagedInstancedScenes) {
  const std::vector<uint8_t>& good = fixture().bytes;
  const SectionEntry inst = section_entry(good, SectionType::Instances);
  const SectionEntry table = section_entry(good, SectionType::ObjectTable);
  const SectionEntry files = section_entry(good, SectionType::ObjectFiles);
  {  // an instance naming an object that does not exist
    std::vector<uint8_t> b = good;
    InstanceRecord r = read_at<InstanceRecord>(b, inst.offset);
    r.object = 4;
    write_at(b, inst.offset, r);
    expect_refused(b, "names object 4 of 4");
  }
  {  // a non-finite transform
    std::vector<uint8_t> b = good;
    InstanceRecord r = read_at<InstanceRecord>(b, inst.offset + sizeof(InstanceRecord));
    r.to_object[1][3] = NAN;
    write_at(b, inst.offset + sizeof(InstanceRecord), r);
    expect_refused(b, "non-finite transform");
  }
  {  // an object placed off its alignment, or out of ObjectFiles
    std::vector<uint8_t> b = good;
    ObjectEntry e = read_at<ObjectEntry>(b, table.offset + sizeof(ObjectEntry));
    e.offset += 8;
    write_at(b, table.offset + sizeof(ObjectEntry), e);
    expect_refused(b, "is not a 64-byte aligned range of ObjectFiles");
    e.offset = files.offset + files.size;
    write_at(b, table.offset + sizeof(ObjectEntry), e);
    expect_refused(b, "is not a 64-byte aligned range of ObjectFiles");
  }
  {  // a damaged object: its own checks name it (its bytes changed under ObjectFiles' checksum)
    std::vector<uint8_t> b = good;
    const ObjectEntry e = read_at<ObjectEntry>(b, table.offset + 2 * sizeof(ObjectEntry));
    FileHeader oh = read_at<FileHeader>(b, e.offset);
    oh.node_pair_count += 1;
    write_at(b, e.offset, oh);
    expect_refused(b, "object 2: header checksum mismatch");
    expect_refused(b, "ObjectFiles) checksum mismatch", false);
  }
  {  // another feature joined to the instances
    std::vector<uint8_t> b = good;
    FileHeader h = header_of(b);
    h.feature_flags |= kFeatureQuantized;
    write_at(b, 0, h);
    expect_refused(b, "stands alone");
  }
  {  // the counts disagree
    std::vector<uint8_t> b = good;
    FileHeader h = header_of(b);
    h.triangle_count += 1;
    write_at(b, 0, h);
    expect_refused(b, "its instances draw");
  }
  {  // a one-level file carrying an instance section
    std::vector<uint8_t> b = fixture().objects[0];
    FileHeader h = header_of(b);
    std::vector<SectionEntry> t(h.section_count);
    std::memcpy(t.data(), b.data() + sizeof(FileHeader), t.size() * sizeof(SectionEntry));
    for (SectionEntry& e : t)
      if (e.type == uint32_t(SectionType::Metadata)) e.type = uint32_t(SectionType::Instances);
    std::memcpy(b.data() + sizeof(FileHeader), t.data(), t.size() * sizeof(SectionEntry));
    expect_refused(b, "has no place in a one-level");
  }
  // Truncated anywhere: refused, never read past the end.
  for (uint64_t cut : {uint64_t(200), files.offset + 100, uint64_t(good.size() - 1)}) {
    std::vector<uint8_t> b(good.begin(), good.begin() + long(cut));
    EXPECT_FALSE(check_bytes(b).ok()) << cut;
  }
}

TEST(Instances, LinkRefusesWhatCannotBeLinked) {
  const auto& objects = fixture().objects;
  auto message = [&](const std::vector<std::vector<uint8_t>>& o, const std::vector<LinkInstance>& i) {
    try {
      compiler::link_scene_bytes(o, i);
    } catch (const LinkError& e) {
      return std::string(e.what());
    }
    return std::string("linked");
  };
  LinkInstance singular;
  singular.to_world[2][2] = 0;
  EXPECT_NE(message(objects, {LinkInstance{}, singular}).find("instance 1: its transform is singular"), std::string::npos);
  LinkInstance far;
  far.object = 9;
  EXPECT_NE(message(objects, {far}).find("instance 0 names object 9 of 4"), std::string::npos);
  LinkInstance huge;
  huge.to_world[0][0] = 1e300;
  EXPECT_NE(message(objects, {huge}).find("not finite in float"), std::string::npos);
  EXPECT_NE(message({fixture().bytes}, {LinkInstance{}}).find("two levels at most"), std::string::npos);
  std::vector<uint8_t> damaged = objects[0];
  damaged[damaged.size() / 2] ^= 0x40;
  EXPECT_NE(message({damaged}, {LinkInstance{}}).find("object 0 (object 0): section"), std::string::npos);
  EXPECT_NE(message(objects, {}).find("no instances"), std::string::npos);
}

// Objects read from files (through LinkObject::read) give the bytes of the same objects in
// memory, each file read exactly once (checked and copied from one read), and a damaged file is
// refused by name.
TEST(Instances, FileObjectsAreReadOnceAndLinkAsTheyWouldFromMemory) {
  const auto& objects = fixture().objects;
  uint64_t bytes_read = 0, total = 0;
  auto from_memory = [](const std::vector<uint8_t>& b, const std::string& name) {
    return compiler::LinkObject{name, b.size(), [&b](uint64_t at, uint64_t n, uint8_t* out) { std::memcpy(out, b.data() + at, n); },
                                b.data()};
  };
  auto from_file = [&](const std::vector<uint8_t>& b, const std::string& name) {
    compiler::LinkObject o = from_memory(b, name);
    o.resident = nullptr;  // read through read(), as object_file's are
    o.read = [&b, &bytes_read](uint64_t at, uint64_t n, uint8_t* out) {
      std::memcpy(out, b.data() + at, n);
      bytes_read += n;
    };
    return o;
  };
  auto link = [&](const std::vector<compiler::LinkObject>& sources) {
    std::vector<uint8_t> out;
    compiler::LinkSink sink{[&](const uint8_t* d, uint64_t n) { out.insert(out.end(), d, d + n); },
                            [&](uint64_t at, const uint8_t* d, uint64_t n) {
                              ASSERT_LE(at + n, out.size());
                              std::memcpy(out.data() + at, d, n);
                            },
                            nullptr};
    compiler::link_scene(sources, fixture().instances, {}, sink);
    return out;
  };
  std::vector<compiler::LinkObject> resident, files, mixed;
  for (size_t k = 0; k < objects.size(); ++k) {
    const std::string name = "object " + std::to_string(k);
    resident.push_back(from_memory(objects[k], name));
    files.push_back(from_file(objects[k], name));
    mixed.push_back(k % 2 ? from_file(objects[k], name) : from_memory(objects[k], name));
    total += objects[k].size();
  }
  EXPECT_EQ(link(resident), fixture().bytes);
  EXPECT_EQ(link(files), fixture().bytes);
  EXPECT_EQ(bytes_read, total);  // once each
  EXPECT_EQ(link(mixed), fixture().bytes);
  std::vector<uint8_t> damaged = objects[2];
  damaged[damaged.size() / 3] ^= 0x10;
  files[2] = from_file(damaged, "object 2");
  try {
    link(files);
    ADD_FAILURE() << "a damaged object file was linked";
  } catch (const LinkError& e) {
    EXPECT_NE(std::string(e.what()).find("object 2 (object 2): "), std::string::npos) << e.what();
  }
}

TEST(Instances, ProgramLinksTracesAndDescribes) {
  const std::string dir = tmp_path("instances_cli");
  std::filesystem::create_directories(dir);
  const char* names[] = {"bunny.qbvh16", "arm.qbvh16"};
  for (int k = 0; k < 2; ++k) {
    std::ofstream(dir + "/" + names[k], std::ios::binary)
        .write(reinterpret_cast<const char*>(fixture().objects[size_t(k)].data()),
               std::streamsize(fixture().objects[size_t(k)].size()));
  }
  std::ofstream(dir + "/scene.json") << R"({"objects": ["bunny.qbvh16", "arm.qbvh16"], "instances": [
    {"object": 0}, {"object": 1, "transform": [[0.01,0,0,0.4],[0,0.01,0,0],[0,0,0.01,0],[0,0,0,1]], "id": 5},
    {"object": 0, "transform": [1,0,0,0, 0,1,0,0.3, 0,0,1,0]}]})";
  const std::string out = dir + "/scene.qbvh16", out4 = dir + "/scene4.qbvh16";
  CliRun r = run_cli("link " + dir + "/scene.json -o " + out + " --threads 1 -q");
  ASSERT_EQ(r.code, 0) << r.err;
  r = run_cli("link " + dir + "/scene.json -o " + out4 + " --threads 4 -q");
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_EQ(run_cli("validate " + out + " -q").code, 0);
  auto read = [](const std::string& p) {
    std::ifstream f(p, std::ios::binary);
    return std::vector<uint8_t>(std::istreambuf_iterator<char>(f), std::istreambuf_iterator<char>());
  };
  EXPECT_EQ(read(out), read(out4));
  // The metadata names the objects as the description writes them: the same bytes whatever
  // path the description is given by.
  const std::string out_dot = dir + "/scene-dot.qbvh16";
  ASSERT_EQ(run_cli("link " + dir + "/./scene.json -o " + out_dot + " -q").code, 0);
  EXPECT_EQ(read(out), read(out_dot));
  EXPECT_NE(Scene::load(out).metadata().find("\"bunny.qbvh16\""), std::string::npos) << Scene::load(out).metadata();
  const Scene s = Scene::load(out);
  ASSERT_EQ(s.instance_count(), 3u);
  EXPECT_EQ(s.instance(1).user_id, 5u);
  EXPECT_EQ(s.instance(2).user_id, 2u);
  // trace writes the instance field, and the hits are the runtime's.
  ASSERT_EQ(run_cli("rays " + out + " --kind diffuse --count 5000 -o " + dir + "/rays.npy -q").code, 0);
  r = run_cli("trace " + out + " --rays " + dir + "/rays.npy --out " + dir + "/hits.npy -q");
  ASSERT_EQ(r.code, 0) << r.err;
  const std::vector<Ray> rays = read_rays_npy(dir + "/rays.npy");
  const std::vector<InstanceHit> hits = parse_instance_hits_npy(read(dir + "/hits.npy"), "hits.npy");
  ASSERT_EQ(hits.size(), rays.size());
  std::vector<InstanceHit> want(rays.size());
  s.trace(rays.data(), want.data(), rays.size(), false, 1);
  EXPECT_EQ(std::memcmp(hits.data(), want.data(), hits.size() * sizeof(InstanceHit)), 0);
  EXPECT_THROW(parse_hits_npy(read(dir + "/hits.npy"), "hits.npy"), NpyError);
  // info describes the two levels.
  r = run_cli("info " + out + " --json");
  ASSERT_EQ(r.code, 0) << r.err;
  const nlohmann::json j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["mode"], "instanced");
  EXPECT_EQ(j["instances"], 3);
  EXPECT_EQ(j["objects"][0]["instances"], 2);
  EXPECT_EQ(j["objects"][1]["mode"], "watertight");
  EXPECT_EQ(j["triangles"].get<uint64_t>(), 2 * object_scenes()[0].header().triangle_count +
                                                 object_scenes()[1].header().triangle_count);
  // Plain object files are placed once each, where they are.
  r = run_cli("link " + dir + "/bunny.qbvh16 " + dir + "/arm.qbvh16 -o " + dir + "/two.qbvh16 -q");
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_EQ(Scene::load(dir + "/two.qbvh16").instance_count(), 2u);
}

TEST(Instances, ProgramRefusesBadDescriptionsAndLeavesNoFile) {
  const std::string dir = tmp_path("instances_cli_bad");
  std::filesystem::create_directories(dir);
  std::ofstream(dir + "/bunny.qbvh16", std::ios::binary)
      .write(reinterpret_cast<const char*>(fixture().objects[0].data()), std::streamsize(fixture().objects[0].size()));
  const std::pair<std::string, std::string> cases[] = {
      {"{\"objects\": [\"bunny.qbvh16\"], \"instances\": [{\"object\": 1}]}", "instance 0 names object 1 of 1"},
      {"{\"objects\": [\"bunny.qbvh16\"], \"instances\": [{\"object\": 0, \"transform\": [1,2,3]}]}", "12 or 16 numbers"},
      {"{\"objects\": [\"missing.qbvh16\"], \"instances\": [{\"object\": 0}]}", "missing.qbvh16: cannot open"},
      {"{\"objects\": [\"bunny.qbvh16\"], \"instances\": [{\"object\": 0, \"transform\": [[1,0,0,0],[0,1,0,0],[0,0,0,0]]}]}",
       "instance 0: its transform is singular"},
      {"{\"objects\": [\"bunny.qbvh16\"]", "not valid JSON"},
  };
  for (const auto& [json, words] : cases) {
    std::ofstream(dir + "/scene.json") << json;
    const std::string out = dir + "/out.qbvh16";
    const CliRun r = run_cli("link " + dir + "/scene.json -o " + out);
    EXPECT_EQ(r.code, 2) << json;
    EXPECT_NE(r.err.find(words), std::string::npos) << r.err;
    EXPECT_FALSE(std::filesystem::exists(out)) << json;
    EXPECT_FALSE(std::filesystem::exists(out + ".tmp-qbvh16")) << json;
  }
}

// A glTF that draws two meshes (bunny00 and fandisk) four times: by translation, by rotation and
// scale, through a parent node, and by a matrix that mirrors. Positions are float, as glTF's.
std::string reused_gltf(bool reuse) {
  using namespace import_test;
  Gltf g = new_gltf();
  nlohmann::json meshes = nlohmann::json::array();
  for (const char* name : {"bunny00.off", "fandisk.off"}) {
    const compiler::SourceMesh m = compiler::import_mesh(cgal_mesh(name));
    std::vector<char> pos, idx;
    for (const auto& p : m.positions)
      for (double c : p) {
        const float f = float(c);
        pos.insert(pos.end(), reinterpret_cast<const char*>(&f), reinterpret_cast<const char*>(&f) + 4);
      }
    for (const auto& t : m.triangles)
      for (uint32_t v : t) idx.insert(idx.end(), reinterpret_cast<const char*>(&v), reinterpret_cast<const char*>(&v) + 4);
    const int pa = add_accessor(g, {{"bufferView", add_view(g, pos)}, {"componentType", 5126},
                                    {"count", m.positions.size()}, {"type", "VEC3"}});
    const int ia = add_accessor(g, {{"bufferView", add_view(g, idx)}, {"componentType", 5125},
                                    {"count", 3 * m.triangles.size()}, {"type", "SCALAR"}});
    const nlohmann::json mesh = {{"primitives", {{{"attributes", {{"POSITION", pa}}}, {"indices", ia}}}}};
    meshes.push_back(mesh);
  }
  g.doc["meshes"] = meshes;
  g.doc["nodes"] = {
      {{"mesh", 0}, {"translation", {0.3, 0, 0}}},
      {{"mesh", 0}, {"rotation", {0, 0.3826834, 0, 0.9238795}}, {"scale", {0.5, 0.5, 0.5}}},
      {{"translation", {0, 0.4, 0}}, {"children", {3}}},
      {{"mesh", 1}, {"scale", {0.2, 0.2, 0.2}}},
      {{"mesh", 1}, {"matrix", {-0.2, 0, 0, 0, 0, 0.2, 0, 0, 0, 0, 0.2, 0, -0.5, 0, 0.1, 1}}}};
  if (!reuse) {  // each mesh drawn once
    g.doc["nodes"][1].erase("mesh");
    g.doc["nodes"][4].erase("mesh");
  }
  g.doc["scenes"] = {{{"nodes", {0, 1, 2, 4}}}};
  g.doc["scene"] = 0;
  const std::string path = tmp_path(reuse ? "reused.gltf" : "drawn_once.gltf");
  write_gltf(path, g, reuse ? "reused.bin" : "drawn_once.bin");
  return path;
}

TEST(Instances, GltfMeshReuseCompilesToInstancesAndFlattensOnRequest) {
  const std::string path = reused_gltf(true);
  compiler::CompileOptions o;
  o.threads = 2;
  compiler::CompileStats stats, flat_stats;
  const std::vector<uint8_t> bytes = compiler::compile_files({path}, o, &stats);
  o.flatten = true;
  const std::vector<uint8_t> flat = compiler::compile_files({path}, o, &flat_stats);
  const Scene s = Scene::from_bytes(bytes.data(), bytes.size(), "reused");
  const Scene f = Scene::from_bytes(flat.data(), flat.size(), "flat");
  ASSERT_TRUE(s.instanced());
  ASSERT_FALSE(f.instanced());
  EXPECT_EQ(s.object_count(), 2u);
  EXPECT_EQ(s.instance_count(), 4u);
  EXPECT_EQ(stats.objects, 2u);
  EXPECT_EQ(stats.instances, 4u);
  EXPECT_EQ(stats.instanced_triangles, s.header().triangle_count);
  EXPECT_EQ(s.header().triangle_count, f.header().triangle_count);  // the same draws
  EXPECT_LT(stats.triangles, flat_stats.triangles);                 // each mesh stored once
  EXPECT_LT(bytes.size(), flat.size());
  EXPECT_EQ(stats.to_json()["instances"], 4);
  // Instance 3 draws through its parent: translation (0, 0.4, 0) then scale 0.2.
  const InstanceRecord& through_parent = s.instance(2);
  EXPECT_FLOAT_EQ(through_parent.to_world[1][3], 0.4f);
  EXPECT_FLOAT_EQ(through_parent.to_world[0][0], 0.2f);
  EXPECT_FLOAT_EQ(s.instance(3).to_world[0][0], -0.2f);  // the mirror
  // The two files are the same scene up to each one's rounding: camera rays hit alike.
  const std::vector<Ray> rays = tools::ray_set(f, "camera", 120, 90, 0, 1);
  uint64_t both = 0, one = 0, far = 0;
  for (const Ray& r : rays) {
    const InstanceHit a = s.intersect_instance(r);
    const Hit b = f.intersect(r);
    if ((a.prim == kInvalidId) != (b.prim == kInvalidId)) {
      ++one;
      continue;
    }
    if (a.prim == kInvalidId) continue;
    ++both;
    far += std::abs(a.t - b.t) > 1e-3f * b.t;
  }
  EXPECT_GT(both, rays.size() / 10);
  EXPECT_LT(one, rays.size() / 200);  // silhouettes may round either way
  EXPECT_LT(far, both / 100);
  const validate::Report r = validate::validate_bytes(FileBuffer::copy(bytes.data(), bytes.size()).data(), bytes.size(), "reused");
  EXPECT_TRUE(r.valid()) << (r.failures.empty() ? "" : r.failures.front());
}

TEST(Instances, GltfThatDrawsEachMeshOnceStaysOneLevel) {
  compiler::CompileOptions o;
  o.threads = 2;
  const std::vector<uint8_t> once = compiler::compile_files({reused_gltf(false)}, o, nullptr);
  EXPECT_EQ(header_of(once).feature_flags & kFeatureInstances, 0u);
  EXPECT_EQ(header_of(once).version_minor, 3);  // watertight wide nodes, as before 1.5
}

}  // namespace
}  // namespace qbvh16::test
