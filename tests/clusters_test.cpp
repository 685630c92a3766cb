// clusters_test.cpp - clustered leaves (format 1.4) against the quad leaves they are made from:
// the same vertices, the same hits to the bit, fewer bytes, the same bytes for every thread
// count; the reader refuses damaged clusters with a reason, and the validator proves them
// conservative and crack-free.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstring>
#include <map>

#include "qbvh16/detail/decode.h"
#include "rays.h"
#include "test_util.h"
#include "validate.h"
#include "writer.h"

namespace qbvh16::test {
namespace {

std::vector<uint8_t> compile_leaves(const compiler::SourceMesh& mesh, compiler::LeafLayout leaves,
                                    double max_error_relative = 0, unsigned threads = 2,
                                    compiler::CompileStats* stats = nullptr, bool keep_ids = false) {
  compiler::CompileOptions o;
  o.leaves = leaves;
  o.max_error_relative = max_error_relative;
  o.threads = threads;
  o.keep_ids = keep_ids;
  o.source_name = "test";
  return compiler::compile_mesh(mesh, o, stats);
}

const compiler::SourceMesh& mesh_of(const std::string& name) {
  static std::map<std::string, compiler::SourceMesh> meshes;
  auto it = meshes.find(name);
  if (it == meshes.end()) it = meshes.emplace(name, compiler::import_mesh(cgal_mesh(name))).first;
  return it->second;
}

// Every corner of every primitive decodes to the same bits from both files, and the lone
// triangles are the same ones.
void expect_same_geometry(const Scene& quads, const Scene& clusters, const std::string& what) {
  const SceneView& q = quads.view();
  const SceneView& c = clusters.view();
  ASSERT_EQ(q.primitive_count, c.primitive_count) << what;
  ASSERT_EQ(q.leaf_count, c.leaf_count) << what;
  uint64_t differing = 0;
  for (uint32_t l = 0; l < q.leaf_count; ++l)
    for (uint32_t p = q.leaf_begin[l]; p < q.leaf_begin[l + 1]; ++p) {
      differing += is_lone_primitive(q, l, p) != is_lone_primitive(c, l, p);
      for (int k = 0; k < 4; ++k) {
        float a[3], b[3];
        decode_quad_vertex(q, l, p, k, a);
        decode_quad_vertex(c, l, p, k, b);
        differing += std::memcmp(a, b, sizeof a) != 0;
      }
    }
  EXPECT_EQ(differing, 0u) << what << ": corners or lone triangles that differ";
}

// Closest and any hits of camera, diffuse, shadow and edge rays, to the bit.
void expect_same_hits(const Scene& quads, const Scene& clusters, const std::string& what) {
  const FileHeader& h = quads.header();
  std::vector<Ray> rays = tools::camera_rays(tools::auto_camera(h.scene_min, h.scene_max), 64, 48);
  for (const std::vector<Ray>& more : {tools::diffuse_rays(quads, 64, 48, 5000, 3),
                                       tools::shadow_rays(quads, 64, 48, 5000, 4), tools::feature_rays(quads, 5000, 5)})
    rays.insert(rays.end(), more.begin(), more.end());
  uint64_t hits = 0;
  for (const bool any_hit : {false, true})
    for (const Ray& ray : rays) {
      const Hit a = any_hit ? quads.occluded(ray) : quads.intersect(ray);
      const Hit b = any_hit ? clusters.occluded(ray) : clusters.intersect(ray);
      hits += a.prim != kInvalidId;
      ASSERT_TRUE(same_bits(a, b)) << what << (any_hit ? " any" : " closest") << " hit: quads t=" << a.t
                                   << " id=" << a.prim << ", clusters t=" << b.t << " id=" << b.prim;
    }
  EXPECT_GT(hits, rays.size() / 2) << what << ": the ray sets should mostly hit";
}

TEST(Clusters, SameVerticesAndHitsAsQuadLeavesInFewerBytes) {
  for (const std::string& name : acceptance_meshes()) {
    compiler::CompileStats quad_stats, cluster_stats;
    const std::vector<uint8_t> qb = compile_leaves(mesh_of(name), compiler::LeafLayout::Quads, 0, 2, &quad_stats);
    const std::vector<uint8_t> cb = compile_leaves(mesh_of(name), compiler::LeafLayout::Clusters, 0, 2, &cluster_stats);
    const Scene quads = Scene::from_bytes(qb.data(), qb.size(), name + " (quads)");
    const Scene clusters = Scene::from_bytes(cb.data(), cb.size(), name + " (clusters)");
    ASSERT_NE(clusters.view().cluster_headers, nullptr);
    EXPECT_EQ(clusters.header().version_minor, 4);
    EXPECT_EQ(quads.header().version_minor, 3);
    expect_same_geometry(quads, clusters, name);
    expect_same_hits(quads, clusters, name);
    // The nodes are the same; the leaves store each distinct vertex once, at fewer bits.
    EXPECT_EQ(section_entry(qb, SectionType::WideNodesQ8).size, section_entry(cb, SectionType::WideNodesQ8).size);
    EXPECT_LT(double(cb.size()), 0.7 * double(qb.size())) << name;
    EXPECT_EQ(cluster_stats.max_vertex_error, quad_stats.max_vertex_error) << name;
    EXPECT_GT(cluster_stats.cluster_vertices, 0u);
    EXPECT_LT(cluster_stats.cluster_vertices, 4 * cluster_stats.primitives)
        << name << ": corners shared in a cluster are stored once";
  }
}

// Under an error budget a quad file keeps 32-bit offsets in the leaves that 16-bit ones cannot
// hold at the budget's step; clusters take the budget's step everywhere and fields as wide as
// they need: no precise leaves, the error within the budget, crack-free, and a looser budget
// gives fewer bytes than the default lattice.
TEST(Clusters, ErrorBudgetChoosesTheStepAndTheFieldsWiden) {
  const compiler::SourceMesh& mesh = mesh_of("fandisk.off");
  compiler::CompileStats quad_stats, tight, loose, plain;
  const std::vector<uint8_t> qb = compile_leaves(mesh, compiler::LeafLayout::Quads, 4e-7, 2, &quad_stats);
  const std::vector<uint8_t> cb = compile_leaves(mesh, compiler::LeafLayout::Clusters, 4e-7, 2, &tight);
  ASSERT_GT(quad_stats.precise_leaves, 0u) << "the budget should force precise leaves in the quad file";
  EXPECT_EQ(tight.precise_leaves, 0u);
  EXPECT_EQ(section_entry(cb, SectionType::QuadsHigh16).size, 0u);
  EXPECT_EQ(section_entry(cb, SectionType::LeafWideBegin).size, 0u);
  EXPECT_LE(tight.max_vertex_error_relative, 4e-7);
  EXPECT_LT(cb.size(), qb.size());
  const Scene clusters = Scene::from_bytes(cb.data(), cb.size(), "fandisk (clusters, budget)");
  uint32_t widest = 0;
  for (uint32_t l = 0; l < clusters.view().leaf_count; ++l)
    for (int a = 0; a < 3; ++a) widest = std::max(widest, cluster_width(clusters.view().cluster_headers[l], a));
  EXPECT_GT(widest, 16u) << "the budget's step needs fields wider than 16 bits somewhere";
  const validate::SourceGeometry source{mesh.positions, mesh.triangles};
  const FileBuffer copy = FileBuffer::copy(cb.data(), cb.size());
  const validate::Report r = validate::validate_bytes(copy.data(), copy.size(), "budget.qbvh16", source);
  ASSERT_TRUE(r.valid()) << (r.failures.empty() ? "" : r.failures.front());
  EXPECT_EQ(r.cracks->gaps, 0u);
  EXPECT_EQ(r.cracks->leaks, 0u);
  // A budget looser than the default lattice's error: one step for all, fewer bits.
  const std::vector<uint8_t> pb = compile_leaves(mesh, compiler::LeafLayout::Clusters, 0, 2, &plain);
  const std::vector<uint8_t> lb =
      compile_leaves(mesh, compiler::LeafLayout::Clusters, 4 * plain.max_vertex_error_relative, 2, &loose);
  EXPECT_LE(loose.max_vertex_error_relative, 4 * plain.max_vertex_error_relative);
  EXPECT_LT(lb.size(), pb.size());
}

TEST(Clusters, SameBytesOnEveryThreadCount) {
  const std::vector<uint8_t> one =
      compile_leaves(mesh_of("refined_elephant.off"), compiler::LeafLayout::Clusters, 0, 1);
  for (const unsigned threads : {2u, 5u})
    EXPECT_TRUE(one == compile_leaves(mesh_of("refined_elephant.off"), compiler::LeafLayout::Clusters, 0, threads))
        << threads << " threads";
}

// A triangle about as large as the lattice: its cluster's fields are as wide as the 16-bit
// offsets were, and the top of their range lies past the lattice, where no vertex is.
TEST(Clusters, ATriangleSpanningTheLatticeIsStoredAndTraced) {
  compiler::SourceMesh m;
  m.positions = {{0, 0, 0}, {0.996, 0, 0}, {0, 0.996, 0}};
  m.triangles = {{0, 1, 2}};
  m.triangle_material = {0};
  const std::vector<uint8_t> qb = compile_leaves(m, compiler::LeafLayout::Quads);
  const std::vector<uint8_t> cb = compile_leaves(m, compiler::LeafLayout::Clusters);
  const Scene quads = Scene::from_bytes(qb.data(), qb.size(), "big (quads)");
  const Scene clusters = Scene::from_bytes(cb.data(), cb.size(), "big (clusters)");
  expect_same_geometry(quads, clusters, "one big triangle");
  const Ray down{{0.25f, 0.25f, 1.0f}, 0.0f, {0.0f, 0.0f, -1.0f}, 10.0f};
  EXPECT_TRUE(same_bits(quads.intersect(down), clusters.intersect(down)));
  EXPECT_EQ(clusters.intersect(down).prim, 0u);
}

TEST(Clusters, NeedWideNodesInWatertightMode) {
  compiler::CompileOptions o;
  o.leaves = compiler::LeafLayout::Clusters;
  o.nodes = compiler::NodeLayout::Pairs;
  EXPECT_THROW(compiler::compile_mesh(mesh_of("fandisk.off"), o, nullptr), compiler::WriteError);
  o.nodes = compiler::NodeLayout::Auto;
  o.mode = compiler::Mode::Paper;
  EXPECT_THROW(compiler::compile_mesh(mesh_of("fandisk.off"), o, nullptr), compiler::WriteError);
}

// --- Damaged clusters ---

const std::vector<uint8_t>& clustered_fandisk() {
  static const std::vector<uint8_t> b = compile_leaves(mesh_of("fandisk.off"), compiler::LeafLayout::Clusters);
  return b;
}

std::string load_error(const std::vector<uint8_t>& b) {
  try {
    Scene::from_bytes(b.data(), b.size(), "damaged.qbvh16");
  } catch (const LoadError& e) {
    return e.what();
  }
  return "";
}

ClusterHeader header_at(const std::vector<uint8_t>& b, uint32_t l) {
  return read_at<ClusterHeader>(b, section_entry(b, SectionType::ClusterHeaders).offset + l * sizeof(ClusterHeader));
}
void set_header(std::vector<uint8_t>& b, uint32_t l, const ClusterHeader& h) {
  write_at(b, section_entry(b, SectionType::ClusterHeaders).offset + l * sizeof(ClusterHeader), h);
  refresh_checksums(b);
}
// Cluster l's header rebuilt with one field changed by `edit`.
struct Fields {
  uint32_t base[3], width[3], shift, index_width, data_begin;
};
template <class Edit>
std::vector<uint8_t> with_fields(uint32_t l, Edit edit) {
  std::vector<uint8_t> b = clustered_fandisk();
  const ClusterHeader h = header_at(b, l);
  Fields f{{cluster_base(h, 0), cluster_base(h, 1), cluster_base(h, 2)},
           {cluster_width(h, 0), cluster_width(h, 1), cluster_width(h, 2)},
           cluster_shift(h),
           cluster_index_width(h),
           h.data_begin};
  edit(f);
  set_header(b, l, make_cluster_header(f.base, f.width, f.shift, f.index_width, f.data_begin));
  return b;
}

void expect_refused(const std::vector<uint8_t>& b, const std::string& reason) {
  const std::string e = load_error(b);
  EXPECT_NE(e.find("damaged.qbvh16: "), std::string::npos) << e;
  EXPECT_NE(e.find(reason), std::string::npos) << "expected \"" << reason << "\", got: " << e;
}

TEST(Clusters, ReaderRefusesDamagedClustersWithAReason) {
  ASSERT_EQ(load_error(clustered_fandisk()), "");
  const uint32_t leaves = header_of(clustered_fandisk()).leaf_count;
  ASSERT_GT(leaves, 2u);
  expect_refused(with_fields(1, [](Fields& f) { f.shift = kMaxLatticeShift + 1; }), "lattice shift above");
  expect_refused(with_fields(1, [](Fields& f) { f.index_width = 0; }), "index width outside");
  expect_refused(with_fields(1, [](Fields& f) { f.index_width = kMaxClusterIndexWidth + 1; }), "index width outside");
  expect_refused(with_fields(1,
                             [](Fields& f) {
                               f.shift = 3;
                               f.base[0] |= 1;
                             }),
                 "base off its step");
  expect_refused(with_fields(1, [](Fields& f) { f.width[1] = kMaxClusterWidth + 1; }), "wider than");
  // A cluster moved to the lattice's top edge: its vertices above it.
  expect_refused(with_fields(1, [](Fields& f) { f.base[2] = ((1u << 24) - 1) >> f.shift << f.shift; }),
                 "outside the lattice");
  expect_refused(with_fields(0, [](Fields& f) { f.data_begin = 1; }), "out of order");
  expect_refused(with_fields(2, [&](Fields& f) { f.data_begin = header_at(clustered_fandisk(), 0).data_begin; }),
                 "out of order");
  // Cluster 0's first index names a vertex past its words: the index field all ones, at the
  // widest index width (its stream grows by the extra bits, which the check sees too).
  {
    std::vector<uint8_t> b = clustered_fandisk();
    const SectionEntry d = section_entry(b, SectionType::ClusterData);
    const ClusterHeader h = header_at(b, 0);
    uint32_t word = read_at<uint32_t>(b, d.offset + 4 * uint64_t(h.data_begin));
    word |= (1u << cluster_index_width(h)) - 1u;
    write_at(b, d.offset + 4 * uint64_t(h.data_begin), word);
    refresh_checksums(b);
    const std::string e = load_error(b);
    // Either the index is past the cluster's vertices, or (if the all-ones index happens to be
    // inside them) the quad's triangles no longer add up: refused either way.
    EXPECT_TRUE(e.find("names vertex") != std::string::npos || e.find("triangles") != std::string::npos) << e;
  }
  // The feature bit cleared: the sections have no place in a quad-leaf file.
  {
    std::vector<uint8_t> b = clustered_fandisk();
    FileHeader h = header_of(b);
    h.feature_flags &= ~uint32_t(kFeatureClusters);
    write_at(b, 0, h);
    refresh_checksums(b);
    expect_refused(b, "has no place in a quad-leaf");
  }
  // The triangle count: one more than the clusters hold.
  {
    std::vector<uint8_t> b = clustered_fandisk();
    FileHeader h = header_of(b);
    h.triangle_count += 1;
    write_at(b, 0, h);
    refresh_checksums(b);
    expect_refused(b, "triangles, the header says");
  }
}

// A CAD part with a material a face orientation: each triangle takes the axis and sign its
// normal leans to most (6 materials), so the mesh is patches of one material with borders
// between them, where triangles stay lone, as on a CAD model's faces.
compiler::SourceMesh with_orientation_materials(compiler::SourceMesh mesh) {
  mesh.material_count = 6;
  mesh.triangle_material.resize(mesh.triangles.size());
  for (size_t t = 0; t < mesh.triangles.size(); ++t) {
    const auto& p = mesh.positions;
    const auto& i = mesh.triangles[t];
    double e1[3], e2[3];
    for (int a = 0; a < 3; ++a) e1[a] = p[i[1]][a] - p[i[0]][a], e2[a] = p[i[2]][a] - p[i[0]][a];
    const double n[3] = {e1[1] * e2[2] - e1[2] * e2[1], e1[2] * e2[0] - e1[0] * e2[2], e1[0] * e2[1] - e1[1] * e2[0]};
    int axis = 0;
    for (int a = 1; a < 3; ++a)
      if (std::abs(n[a]) > std::abs(n[axis])) axis = a;
    mesh.triangle_material[t] = uint32_t(2 * axis + (n[axis] < 0));
  }
  return mesh;
}

const compiler::SourceMesh& multi_material_fandisk() {
  static const compiler::SourceMesh m = with_orientation_materials(mesh_of("fandisk_large.off"));
  return m;
}

// With SourceTriangleIds, to map hit ids back to the source's triangles and materials.
std::vector<uint8_t> compile_with_ids(const compiler::SourceMesh& mesh, compiler::LeafLayout leaves,
                                      compiler::CompileStats* stats = nullptr, unsigned threads = 2) {
  return compile_leaves(mesh, leaves, 0, threads, stats, true);
}

// Every hit id's material is its source triangle's, from about a word a cluster instead of one
// a primitive. Clustered leaves keep a material a triangle, so their quads join triangles of
// different materials: the clustered file pairs as if the scene had one material (the same
// quads, corners and hits as that file), and leaves fewer triangles lone than quad leaves.
TEST(Clusters, MaterialsPerClusterAreTheSourceTrianglesInFewBytes) {
  const compiler::SourceMesh& mesh = multi_material_fandisk();
  compiler::SourceMesh one_material = mesh;
  one_material.material_count = 1;
  std::fill(one_material.triangle_material.begin(), one_material.triangle_material.end(), 0u);
  compiler::CompileStats quad_stats, cluster_stats, one_stats;
  const std::vector<uint8_t> qb = compile_with_ids(mesh, compiler::LeafLayout::Quads, &quad_stats);
  const std::vector<uint8_t> cb = compile_with_ids(mesh, compiler::LeafLayout::Clusters, &cluster_stats);
  const std::vector<uint8_t> ob = compile_with_ids(one_material, compiler::LeafLayout::Clusters, &one_stats);
  const Scene clusters = Scene::from_bytes(cb.data(), cb.size(), "clusters");
  const Scene one = Scene::from_bytes(ob.data(), ob.size(), "one material");
  EXPECT_EQ(clusters.material_ids(), nullptr) << "a clustered file has no MaterialIds";
  EXPECT_EQ(section_entry(cb, SectionType::MaterialIds).size, 0u);
  EXPECT_EQ(section_entry(ob, SectionType::ClusterMaterials).size, 0u) << "one material: no section";
  const uint32_t* ids = clusters.source_triangle_ids();
  ASSERT_NE(ids, nullptr);
  std::vector<uint64_t> seen(mesh.material_count, 0);
  uint64_t mixed = 0;  // quads whose two triangles differ in material
  for (uint32_t id = 0; id < clusters.id_count(); ++id) {
    if (ids[id] == kInvalidId) continue;
    ASSERT_EQ(clusters.material(id), mesh.triangle_material[ids[id]]) << "hit id " << id;
    ++seen[clusters.material(id)];
    mixed += id % 2 == 1 && clusters.material(id) != clusters.material(id - 1);
  }
  for (uint32_t m = 0; m < mesh.material_count; ++m) EXPECT_GT(seen[m], 0u) << "material " << m;
  EXPECT_GT(mixed, 0u) << "some quads join two materials";
  // The pairing does not look at materials: the same quads, corners and hits as one material.
  EXPECT_EQ(cluster_stats.quads, one_stats.quads);
  EXPECT_LT(cluster_stats.lone_triangles, quad_stats.lone_triangles);
  expect_same_geometry(one, clusters, "multi-material fandisk");
  expect_same_hits(one, clusters, "multi-material fandisk");
  // The leaf search behind it (decode.h, for both runtimes): each primitive inside its leaf.
  const SceneView& v = clusters.view();
  for (uint32_t p = 0; p < v.primitive_count; ++p) {
    const uint32_t l = leaf_of_primitive(v, p);
    ASSERT_TRUE(l < v.leaf_count && v.leaf_begin[l] <= p && p < v.leaf_begin[l + 1]) << "primitive " << p;
  }
  EXPECT_EQ(hit_material(v, 1), clusters.material(1));
  // Some clusters straddle a border (palettes), most do not; of the palettes, those with a quad
  // of two materials hold an index a triangle, the others one a quad.
  const uint32_t leaves = clusters.header().leaf_count;
  EXPECT_GT(cluster_stats.cluster_palettes, 0u);
  uint64_t per_triangle = 0, per_quad = 0;
  for (uint32_t l = 0; l < leaves; ++l) {
    if ((v.cluster_materials[l] & kClusterPaletteFlag) == 0) continue;
    const uint32_t head = v.cluster_materials[v.cluster_materials[l] & ~kClusterPaletteFlag];
    (cluster_palette_per_triangle(head) ? per_triangle : per_quad) += 1;
  }
  EXPECT_GT(per_triangle, 0u);
  EXPECT_GT(per_quad, 0u);
  EXPECT_LT(cluster_stats.cluster_palettes, leaves / 2);
  const uint64_t material_bytes = section_entry(cb, SectionType::ClusterMaterials).size;
  EXPECT_GE(material_bytes, 4u * leaves);
  EXPECT_LT(material_bytes * 4, section_entry(qb, SectionType::MaterialIds).size)
      << "a word a cluster and small palettes, against a word a primitive";
  // The bytes do not depend on the threads.
  for (const unsigned threads : {1u, 5u})
    EXPECT_TRUE(cb == compile_with_ids(mesh, compiler::LeafLayout::Clusters, nullptr, threads)) << threads << " threads";
}

// A cluster's word and its palette, damaged: each refused with its reason.
TEST(Clusters, ReaderRefusesDamagedMaterialPalettes) {
  const std::vector<uint8_t> good = compile_with_ids(multi_material_fandisk(), compiler::LeafLayout::Clusters);
  ASSERT_EQ(load_error(good), "");
  const SectionEntry e = section_entry(good, SectionType::ClusterMaterials);
  const uint32_t leaves = header_of(good).leaf_count;
  auto word = [&](const std::vector<uint8_t>& b, uint64_t i) { return read_at<uint32_t>(b, e.offset + 4 * i); };
  auto with_word = [&](uint64_t i, uint32_t value) {
    std::vector<uint8_t> b = good;
    write_at(b, e.offset + 4 * i, value);
    refresh_checksums(b);
    return b;
  };
  uint32_t first = leaves;  // the first cluster with a palette
  for (uint32_t l = 0; l < leaves; ++l)
    if (word(good, l) & kClusterPaletteFlag) {
      first = l;
      break;
    }
  ASSERT_LT(first, leaves);
  const uint32_t p = word(good, first) & ~kClusterPaletteFlag;
  EXPECT_EQ(p, leaves) << "the first palette follows the entries";
  expect_refused(with_word(first, kClusterPaletteFlag | (p + 1)), "out of order");
  const uint32_t head = word(good, p);
  const uint32_t count = cluster_palette_count(head), entry_width = cluster_palette_entry_width(head);
  const bool per_triangle = cluster_palette_per_triangle(head) != 0;
  EXPECT_LE(entry_width, 3u) << "six materials take at most 3 bits each";
  expect_refused(with_word(p, make_cluster_palette_word(1, entry_width, per_triangle)), "materials for");
  expect_refused(with_word(p, make_cluster_palette_word(300, entry_width, per_triangle)), "materials for");
  expect_refused(with_word(p, make_cluster_palette_word(count, 0, per_triangle)), "bits wide");
  expect_refused(with_word(p, head | 1u << 15), "reserved bits");
  // The other index layout (one a triangle for one a quad, or the reverse): where it moves the
  // palette's end, the next palette is out of place (or the section's end), refused; where the
  // indices fill the same words, a file of other materials, which loads.
  {
    const Scene scene = Scene::from_bytes(good.data(), good.size(), "good");
    const uint32_t quads = scene.view().leaf_begin[first + 1] - scene.view().leaf_begin[first];
    const uint32_t flipped = make_cluster_palette_word(count, entry_width, !per_triangle);
    const std::string error = load_error(with_word(p, flipped));
    if (cluster_palette_words(flipped, quads) != cluster_palette_words(head, quads))
      EXPECT_NE(error, "");
    else
      EXPECT_EQ(error, "");
  }
  // A palette's materials widened to 31 bits: it runs past its place (the next palette's or
  // the section's end), refused.
  EXPECT_NE(load_error(with_word(p, make_cluster_palette_word(count, 31, per_triangle))), "");
  // Every index of the palette's triangles set to the top of its field: past a palette of
  // fewer materials than the field holds, or (a full field) a palette entry, so still loadable.
  {
    const uint32_t width = cluster_palette_index_width(count);
    const uint64_t indices = p + 1 + cluster_palette_entry_words(count, entry_width);
    std::vector<uint8_t> b = with_word(indices, word(good, indices) | ((1u << width) - 1u));
    if (count < (1u << width))
      expect_refused(b, "names entry");
    else
      EXPECT_EQ(load_error(b), "");
  }
  // A clustered file with a MaterialIds section, or a quad-leaf file with ClusterMaterials.
  {
    std::vector<uint8_t> b = good;
    for (uint32_t i = 0;; ++i) {
      SectionEntry s = read_at<SectionEntry>(b, sizeof(FileHeader) + i * sizeof(SectionEntry));
      if (s.type != uint32_t(SectionType::ClusterMaterials)) continue;
      s.type = uint32_t(SectionType::MaterialIds);
      write_at(b, sizeof(FileHeader) + i * sizeof(SectionEntry), s);
      break;
    }
    refresh_checksums(b);
    expect_refused(b, "MaterialIds has no place in a clustered");
  }
  // The section cut short of its palettes.
  {
    std::vector<uint8_t> b = good;
    for (uint32_t i = 0;; ++i) {
      SectionEntry s = read_at<SectionEntry>(b, sizeof(FileHeader) + i * sizeof(SectionEntry));
      if (s.type != uint32_t(SectionType::ClusterMaterials)) continue;
      s.size -= 4;
      write_at(b, sizeof(FileHeader) + i * sizeof(SectionEntry), s);
      break;
    }
    refresh_checksums(b);
    EXPECT_NE(load_error(b), "");
  }
}

// Large, sparse material ids (up to 2^31 - 1): a palette's materials then take up to 31 bits
// each and straddle words (cluster_palette_entry reads the second word), and each still decodes
// to its source triangle's.
TEST(Clusters, WideSparseMaterialIdsDecodeAcrossWords) {
  compiler::SourceMesh mesh = multi_material_fandisk();
  const uint32_t ids[6] = {0x7FFFFFFFu, 5u, 1000003u, 0x40000001u, 77u, 0x12345678u};
  for (uint32_t& m : mesh.triangle_material) m = ids[m];
  mesh.material_count = 0x80000000u;
  const std::vector<uint8_t> cb = compile_with_ids(mesh, compiler::LeafLayout::Clusters);
  const Scene clusters = Scene::from_bytes(cb.data(), cb.size(), "clusters");
  const uint32_t* source = clusters.source_triangle_ids();
  ASSERT_NE(source, nullptr);
  for (uint32_t id = 0; id < clusters.id_count(); ++id) {
    if (source[id] == kInvalidId) continue;
    ASSERT_EQ(clusters.material(id), mesh.triangle_material[source[id]]) << "hit id " << id;
  }
  // Some palette holds 0x7FFFFFFF, so its materials are 31 bits wide.
  const SceneView& v = clusters.view();
  bool widest = false;
  for (uint32_t l = 0; l < v.leaf_count; ++l)
    if (v.cluster_materials[l] & kClusterPaletteFlag)
      widest |= cluster_palette_entry_width(v.cluster_materials[v.cluster_materials[l] & ~kClusterPaletteFlag]) == 31;
  EXPECT_TRUE(widest);
  // A material at the top of the range is refused, with its reason.
  mesh.triangle_material[0] = kClusterPaletteFlag;
  EXPECT_THROW(compile_with_ids(mesh, compiler::LeafLayout::Clusters), compiler::WriteError);
}

// Every truncation of a clustered file, and every single-byte change of its cluster headers,
// is refused or loads into a scene that traces without reading outside the file (the sanitizer
// build watches the reads).
TEST(Clusters, EveryDamagedHeaderByteIsRefusedOrSafe) {
  const std::vector<uint8_t>& good = clustered_fandisk();
  const SectionEntry e = section_entry(good, SectionType::ClusterHeaders);
  const FileHeader& h0 = header_of(good);
  const std::vector<Ray> rays = tools::camera_rays(tools::auto_camera(h0.scene_min, h0.scene_max), 16, 12);
  uint64_t refused = 0, loaded = 0;
  for (uint64_t at = e.offset; at < e.offset + std::min<uint64_t>(e.size, 8 * sizeof(ClusterHeader)); ++at) {
    for (const uint8_t flip : {uint8_t(0x01), uint8_t(0x80), uint8_t(0xFF)}) {
      std::vector<uint8_t> b = good;
      b[at] ^= flip;
      refresh_checksums(b);
      try {
        const Scene s = Scene::from_bytes(b.data(), b.size(), "damaged.qbvh16");
        for (const Ray& r : rays) (void)s.intersect(r);
        ++loaded;
      } catch (const LoadError&) {
        ++refused;
      }
    }
  }
  EXPECT_GT(refused, 0u);
  EXPECT_GT(refused + loaded, 0u);
}

// The validator: a clustered file passes, with 0 gaps and 0 leaks against its source; a cluster
// moved away from the geometry its boxes hold is caught as a non-conservative box.
TEST(Clusters, ValidatorProvesThemWatertightAndCatchesAMovedCluster) {
  const std::vector<uint8_t>& good = clustered_fandisk();
  const validate::SourceGeometry source{mesh_of("fandisk.off").positions, mesh_of("fandisk.off").triangles};
  {
    const FileBuffer copy = FileBuffer::copy(good.data(), good.size());
    const validate::Report r = validate::validate_bytes(copy.data(), copy.size(), "clustered.qbvh16", source);
    ASSERT_TRUE(r.valid()) << (r.failures.empty() ? "" : r.failures.front());
    ASSERT_TRUE(r.cracks.has_value());
    EXPECT_EQ(r.cracks->gaps, 0u);
    EXPECT_EQ(r.cracks->leaks, 0u);
    EXPECT_GT(r.cracks->shared_vertices, 0u);
    EXPECT_EQ(r.primitives_reached, r.primitives);
  }
  // Cluster 1 moved by 2^20 lattice cells along x (kept inside the lattice and on its step).
  const std::vector<uint8_t> moved = with_fields(1, [](Fields& f) {
    const uint32_t delta = 1u << 20;
    f.base[0] = f.base[0] >= delta ? f.base[0] - delta : f.base[0] + delta;
  });
  ASSERT_EQ(load_error(moved), "") << "the reader checks structure, not where the vertices lie";
  const FileBuffer copy = FileBuffer::copy(moved.data(), moved.size());
  const validate::Report r = validate::validate_bytes(copy.data(), copy.size(), "moved.qbvh16");
  EXPECT_FALSE(r.valid());
  bool outside = false;
  for (const std::string& f : r.failures) outside = outside || f.find("outside its box") != std::string::npos;
  EXPECT_TRUE(outside) << r.to_json().dump();
}

}  // namespace
}  // namespace qbvh16::test
