// compile_test.cpp - the acceptance properties on CGAL's meshes: size, validity,
// determinism, and agreement of paper and float modes within the reported decode error.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <numeric>
#include <tuple>
#include <unordered_map>

#include "matching.h"
#include "memory_plan.h"
#include "qbvh16/atomic_file.h"
#include "qbvh16/detail/decode.h"
#include "qbvh16/splitmix64.h"
#include "quads.h"
#include "quantize.h"
#include "rays.h"
#include "reference_surface.h"
#include "side_by_side.h"
#include "subdivide.h"
#include "test_util.h"
#include "validate.h"
#include "writer.h"

namespace qbvh16::test {
namespace {

uint64_t ray_count() {
  const char* env = std::getenv("QBVH16_TEST_RAYS");  // the closing-note figures use 1000000
  return env ? std::strtoull(env, nullptr, 10) : 100000;
}

class AcceptanceMesh : public ::testing::TestWithParam<std::string> {};

TEST_P(AcceptanceMesh, SizesValidityDeterminismAndModeAgreement) {
  const std::string name = GetParam();
  const compiler::SourceMesh mesh = compiler::import_mesh(cgal_mesh(name));
  compiler::CompileStats paper_stats, float_stats;
  const std::vector<uint8_t> paper = compile_bytes(mesh, compiler::Mode::Paper, 16, 2, &paper_stats);
  const std::vector<uint8_t> flt = compile_bytes(mesh, compiler::Mode::Float, 4, 2, &float_stats);

  // Size: the paper's 15.5 bytes/triangle, and the uncompressed baseline near its ~60.
  EXPECT_LE(paper_stats.bytes_per_triangle(), 15.5) << name;
  EXPECT_GT(float_stats.bytes_per_triangle(), 45.0) << name;
  EXPECT_LT(float_stats.bytes_per_triangle(), 75.0) << name;
  EXPECT_GT(paper_stats.quad_share(), 0.5) << name;
  EXPECT_EQ(paper_stats.triangles, mesh.triangles.size());

  // Watertight mode costs next to nothing over paper mode (the issue allows 5%).
  compiler::CompileStats tight_stats;
  const std::vector<uint8_t> tight = compile_bytes(mesh, compiler::Mode::Watertight, 16, 2, &tight_stats);
  EXPECT_LE(tight_stats.bytes_per_triangle(), 1.05 * paper_stats.bytes_per_triangle()) << name;

  // All validate.
  for (const auto* bytes : {&paper, &flt, &tight}) {
    const validate::Report r =
        validate::validate_bytes(FileBuffer::copy(bytes->data(), bytes->size()).data(), bytes->size(), name);
    EXPECT_TRUE(r.valid()) << name << ": " << (r.failures.empty() ? "" : r.failures.front());
    EXPECT_EQ(r.primitives_reached, r.primitives);
  }

  // Same bytes whatever the thread count.
  EXPECT_EQ(compile_bytes(mesh, compiler::Mode::Paper, 16, 1), paper) << name;

  // Closest hits of the two modes agree within the decode errors the compiler reports.
  const Scene ps = Scene::from_bytes(paper.data(), paper.size(), name);
  const Scene fs = Scene::from_bytes(flt.data(), flt.size(), name);
  const FileHeader& h = ps.header();
  const uint64_t n = ray_count();
  const int side = int(std::sqrt(double(n) / 2));  // half camera rays, half random rays
  std::vector<Ray> rays = tools::camera_rays(tools::auto_camera(h.scene_min, h.scene_max), side, side);
  const std::vector<Ray> random = tools::random_rays(h.scene_min, h.scene_max, n - rays.size(), 5);
  rays.insert(rays.end(), random.begin(), random.end());
  std::vector<Hit> ph(rays.size()), fh(rays.size());
  ps.trace(rays.data(), ph.data(), rays.size(), false, 2);
  fs.trace(rays.data(), fh.data(), rays.size(), false, 2);

  const double diagonal = paper_stats.scene_diagonal;
  const double slack = 1e-6 * diagonal;  // float rounding of t and of the hit point
  const double budget = paper_stats.max_vertex_error + float_stats.max_vertex_error + slack;
  uint64_t both = 0, hit_miss = 0, far_apart = 0;
  for (size_t i = 0; i < rays.size(); ++i) {
    const bool p_hit = ph[i].prim != kInvalidId, f_hit = fh[i].prim != kInvalidId;
    if (p_hit != f_hit) {
      ++hit_miss;
      continue;
    }
    if (!p_hit) continue;
    ++both;
    // The surfaces are at most `budget` apart; along the ray that is budget / |cos|.
    const Triangle t = fs.triangle(fh[i].prim);
    double e1[3], e2[3], nrm[3], d[3];
    for (int a = 0; a < 3; ++a) {
      e1[a] = double(t.p[1][a]) - t.p[0][a];
      e2[a] = double(t.p[2][a]) - t.p[0][a];
      d[a] = rays[i].dir[a];
    }
    nrm[0] = e1[1] * e2[2] - e1[2] * e2[1];
    nrm[1] = e1[2] * e2[0] - e1[0] * e2[2];
    nrm[2] = e1[0] * e2[1] - e1[1] * e2[0];
    const double nl = std::sqrt(nrm[0] * nrm[0] + nrm[1] * nrm[1] + nrm[2] * nrm[2]);
    const double dl = std::sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
    const double cosine = nl > 0 ? std::fabs(nrm[0] * d[0] + nrm[1] * d[1] + nrm[2] * d[2]) / (nl * dl) : 0.0;
    const double apart = std::fabs(double(ph[i].t) - double(fh[i].t)) * dl;
    far_apart += apart > budget / std::max(cosine, 1e-3) + slack;
  }
  std::printf(
      "%s: %zu rays, %llu hit in both modes, %llu hit in one only, %llu farther apart than the error "
      "allows; paper %.2f B/tri, float %.2f B/tri, max error paper %.3g float %.3g (diag %.3g)\n",
      name.c_str(), rays.size(), (unsigned long long)both, (unsigned long long)hit_miss, (unsigned long long)far_apart,
      paper_stats.bytes_per_triangle(), float_stats.bytes_per_triangle(), paper_stats.max_vertex_error,
      float_stats.max_vertex_error, diagonal);
  EXPECT_GT(both, rays.size() / 20) << "the ray sets should hit the mesh often";
  // Disagreement is confined to silhouettes, where a shift of one decode error changes what a
  // grazing ray meets: a tiny fraction of the rays.
  EXPECT_LE(hit_miss, rays.size() / 1000) << name;
  EXPECT_LE(far_apart, both / 1000) << name;

  // Every paper-mode hit lies on the source surface within the reported decode error.
  std::vector<std::array<validate::ReferenceSurface::Point, 3>> source;
  for (const auto& tri : mesh.triangles)
    source.push_back({mesh.positions[tri[0]], mesh.positions[tri[1]], mesh.positions[tri[2]]});
  const validate::ReferenceSurface surface(source);
  double worst = 0;
  for (size_t i = 0; i < rays.size(); i += 7) {
    if (ph[i].prim == kInvalidId) continue;
    const Triangle t = ps.triangle(ph[i].prim);
    const double u = ph[i].u, v = ph[i].v;
    validate::ReferenceSurface::Point p;
    for (int a = 0; a < 3; ++a) p[a] = (1 - u - v) * t.p[0][a] + u * t.p[1][a] + v * t.p[2][a];
    worst = std::max(worst, surface.distance(p));
  }
  EXPECT_LE(worst, paper_stats.max_vertex_error + slack) << name;
}

INSTANTIATE_TEST_SUITE_P(Cgal, AcceptanceMesh, ::testing::ValuesIn(acceptance_meshes()), [](const auto& info) {
  std::string s = info.param.substr(0, info.param.find('.'));
  for (char& c : s)
    if (!std::isalnum(static_cast<unsigned char>(c))) c = '_';
  return s;
});

TEST(Compile, BoxRoundingIsOutwardAndTight) {
  const float origin = -3.25f, step = 0.0078125f * 1.1f;
  for (float x : {-3.25f, -3.0f, 0.0f, 1.2345f, 100.0f * step - 3.25f}) {
    const uint16_t lo = compiler::quantize_box_lo(origin, step, x);
    const uint16_t hi = compiler::quantize_box_hi(origin, step, x);
    EXPECT_LE(decode_box_coordinate(origin, step, lo), x);
    EXPECT_GE(decode_box_coordinate(origin, step, hi), x);
    if (lo < kQuantizedBoxMax) {
      EXPECT_GT(decode_box_coordinate(origin, step, uint16_t(lo + 1)), x);
    }
    if (hi > 0) {
      EXPECT_LT(decode_box_coordinate(origin, step, uint16_t(hi - 1)), x);
    }
  }
}

TEST(Compile, QuadsKeepBothSourceTrianglesWithTheirWinding) {
  const compiler::SourceMesh mesh = compiler::import_mesh(cgal_mesh("bunny00.off"));
  const compiler::QuadPairing pairing = compiler::pair_triangles(mesh);
  EXPECT_EQ(2 * pairing.quads + pairing.lone_triangles, mesh.triangles.size());
  std::vector<int> seen(mesh.triangles.size(), 0);
  auto same_cycle = [](std::array<uint32_t, 3> a, std::array<uint32_t, 3> b) {
    for (int r = 0; r < 3; ++r) {
      if (a == b) return true;
      std::rotate(b.begin(), b.begin() + 1, b.end());
    }
    return false;
  };
  for (const compiler::SourcePrimitive& p : pairing.primitives) {
    const auto& v = p.vertex;
    ASSERT_TRUE(same_cycle({v[0], v[1], v[2]}, mesh.triangles[p.source_triangle[0]]));
    ++seen[p.source_triangle[0]];
    if (!p.lone()) {
      ASSERT_TRUE(same_cycle({v[0], v[2], v[3]}, mesh.triangles[p.source_triangle[1]]));
      ++seen[p.source_triangle[1]];
    }
  }
  for (int s : seen) ASSERT_EQ(s, 1);
}

// The greedy pairing alone leaves about 5% of these meshes' triangles lone; the augmenting
// paths after it pair all but a few, and the result keeps every triangle once with its winding
// (the test above, on a mesh that takes paths).
TEST(Compile, AugmentingPathsPairNearlyEveryTriangle) {
  for (const char* name : {"armadillo.off", "bunny00.off", "refined_elephant.off", "fandisk_large.off"}) {
    const compiler::SourceMesh mesh = compiler::import_mesh(cgal_mesh(name));
    const compiler::QuadPairing pairing = compiler::pair_triangles(mesh);
    const uint64_t lone_by_choice = pairing.lone_triangles - pairing.unpairable_triangles;
    EXPECT_LE(lone_by_choice, mesh.triangles.size() / 200)
        << name << ": " << lone_by_choice << " of " << mesh.triangles.size() << " triangles lone";
  }
}

}  // namespace
}  // namespace qbvh16::test

namespace qbvh16::test {
namespace {

TEST(Compile, SweepSahBuildsValidDeterministicFiles) {
  const compiler::SourceMesh mesh = compiler::import_mesh(cgal_mesh("fandisk.off"));
  compiler::CompileOptions o;
  o.sah_bins = 0;
  compiler::CompileStats sweep, binned;
  o.threads = 1;
  const std::vector<uint8_t> one = compiler::compile_mesh(mesh, o, &sweep);
  o.threads = 2;
  EXPECT_EQ(compiler::compile_mesh(mesh, o, nullptr), one);
  const validate::Report r =
      validate::validate_bytes(FileBuffer::copy(one.data(), one.size()).data(), one.size(), "sweep");
  EXPECT_TRUE(r.valid());
  o.sah_bins = 32;
  compiler::compile_mesh(mesh, o, &binned);
  // Binning approximates the sweep; on a real mesh it stays within a few percent of it.
  EXPECT_LT(binned.sah_cost, 1.05 * sweep.sah_cost);
  EXPECT_GT(binned.sah_cost, 0.95 * sweep.sah_cost);
}

}  // namespace
}  // namespace qbvh16::test

namespace qbvh16::test {
namespace {

// --keep-ids: every hit id maps to the source triangle whose corners it decodes (within the
// reported error, in some rotation); without it, the section is absent.
TEST(Compile, KeepIdsMapsHitIdsToSourceTriangles) {
  const compiler::SourceMesh mesh = compiler::import_mesh(cgal_mesh("fandisk.off"));
  for (auto mode : {compiler::Mode::Paper, compiler::Mode::Watertight, compiler::Mode::Float}) {
    compiler::CompileOptions o;
    o.mode = mode;
    const std::vector<uint8_t> plain = compiler::compile_mesh(mesh, o, nullptr);
    EXPECT_EQ(Scene::from_bytes(plain.data(), plain.size(), "plain").source_triangle_ids(), nullptr);
    o.keep_ids = true;
    compiler::CompileStats stats;
    const std::vector<uint8_t> kept = compiler::compile_mesh(mesh, o, &stats);
    const Scene scene = Scene::from_bytes(kept.data(), kept.size(), "kept");
    const uint32_t* ids = scene.source_triangle_ids();
    ASSERT_NE(ids, nullptr);
    std::vector<int> seen(mesh.triangles.size(), 0);
    for (uint32_t id = 0; id < scene.id_count(); ++id) {
      if (ids[id] == kInvalidId) continue;
      ASSERT_LT(ids[id], mesh.triangles.size());
      ++seen[ids[id]];
      const Triangle t = scene.triangle(id);
      double best = INFINITY;
      for (int r = 0; r < 3; ++r) {
        double worst = 0;
        for (int k = 0; k < 3; ++k) {
          const auto& p = mesh.positions[mesh.triangles[ids[id]][(k + r) % 3]];
          double d2 = 0;
          for (int a = 0; a < 3; ++a) d2 += (p[a] - t.p[k][a]) * (p[a] - t.p[k][a]);
          worst = std::max(worst, std::sqrt(d2));
        }
        best = std::min(best, worst);
      }
      ASSERT_LE(best, stats.max_vertex_error * (1 + 1e-9)) << "hit id " << id;
    }
    for (int s : seen) ASSERT_EQ(s, 1) << "every source triangle appears once";
  }
}

}  // namespace
}  // namespace qbvh16::test

namespace qbvh16::test {
namespace {

// Regression: armadillo moved 1e7 from the origin and read as float (as OpenMesh's readers do)
// collapses neighbouring vertices; welding then makes non-manifold vertices and degenerate
// triangles, on which OpenMesh's add_face once aborted the process. The pairing needs no
// manifold vertices; the degenerate triangles stay lone, and the file is valid.
TEST(Compile, CollapsedNonManifoldVerticesDoNotCrashThePairing) {
  compiler::SourceMesh mesh = compiler::import_mesh(cgal_mesh("armadillo.off"));
  for (auto& p : mesh.positions)
    for (double& c : p) c = double(float(c + 1e7));
  compiler::weld_positions(mesh);
  const compiler::QuadPairing pairing = compiler::pair_triangles(mesh);
  EXPECT_GT(pairing.unpairable_triangles, 0u) << "the case must exercise the rules";
  for (auto mode : {compiler::Mode::Paper, compiler::Mode::Watertight}) {
    const std::vector<uint8_t> bytes = compile_bytes(mesh, mode);
    const validate::Report r =
        validate::validate_bytes(FileBuffer::copy(bytes.data(), bytes.size()).data(), bytes.size(), "armadillo+1e7");
    EXPECT_TRUE(r.valid()) << (r.failures.empty() ? "" : r.failures.front());
  }
}

}  // namespace
}  // namespace qbvh16::test

namespace qbvh16::test {
namespace {

// The rules of triangle_adjacency.h, written out with a hash map of each edge's uses: the
// reference the parallel builder must match exactly.
std::vector<std::array<uint32_t, 3>> neighbours_by_map(const compiler::SourceMesh& mesh) {
  const uint32_t n = uint32_t(mesh.triangles.size());
  std::unordered_map<uint64_t, std::vector<std::pair<uint32_t, int>>> uses;  // edge -> (triangle, slot)
  for (uint32_t t = 0; t < n; ++t) {
    const auto& v = mesh.triangles[t];
    if (v[0] == v[1] || v[1] == v[2] || v[2] == v[0]) continue;
    for (int k = 0; k < 3; ++k) {
      const uint32_t a = v[k], b = v[(k + 1) % 3];
      uses[uint64_t(std::min(a, b)) << 32 | std::max(a, b)].emplace_back(t, k);
    }
  }
  std::vector<std::array<uint32_t, 3>> out(n, {compiler::kNoTriangle, compiler::kNoTriangle, compiler::kNoTriangle});
  for (const auto& [edge, list] : uses) {
    if (list.size() != 2) continue;
    const auto [t, kt] = list[0];
    const auto [u, ku] = list[1];
    const auto& a = mesh.triangles[t];
    const auto& b = mesh.triangles[u];
    const bool opposite = a[kt] == b[(ku + 1) % 3] && a[(kt + 1) % 3] == b[ku];
    if (t == u || !opposite || a[(kt + 2) % 3] == b[(ku + 2) % 3] ||
        mesh.triangle_material[t] != mesh.triangle_material[u])
      continue;
    out[t][kt] = u;
    out[u][ku] = t;
  }
  return out;
}

// Messy meshes for the pairing's rules: armadillo moved 1e7 from the origin and read as float
// (collapsed, non-manifold vertices), a soup of random triangles over few vertices (edges of
// one direction twice, of three or more faces, repeated corners), disjoint triangles some of
// which come twice (and every fifth with a partner across its first edge), and bunny with materials by triangle index.
std::vector<compiler::SourceMesh> messy_meshes() {
  std::vector<compiler::SourceMesh> out;
  out.push_back(compiler::import_mesh(cgal_mesh("armadillo.off")));
  for (auto& p : out.back().positions)
    for (double& c : p) c = double(float(c + 1e7));
  compiler::weld_positions(out.back());
  compiler::SourceMesh soup;
  soup.positions.resize(60);
  SplitMix64 rng{31};
  for (auto& p : soup.positions) p = {rng.uniform(), rng.uniform(), rng.uniform()};
  for (int t = 0; t < 4000; ++t)
    soup.triangles.push_back({uint32_t(rng.next() % 60), uint32_t(rng.next() % 60), uint32_t(rng.next() % 60)});
  soup.triangle_material.assign(soup.triangles.size(), 0);
  out.push_back(soup);
  compiler::SourceMesh apart;
  for (uint32_t t = 0; t < 3 * 3000; ++t) apart.positions.push_back({double(t % 3), double(t / 3), double(t % 5)});
  for (uint32_t t = 0; t < 3000; ++t) apart.triangles.push_back({3 * t, 3 * t + 1, 3 * t + 2});
  for (uint32_t t = 0; t < 3000; t += 7) apart.triangles.push_back({3 * t, 3 * t + 1, 3 * t + 2});
  for (uint32_t t = 0; t < 3000; t += 5) {
    apart.positions.push_back({-1.0, double(t), 0.5});
    apart.triangles.push_back({3 * t + 1, 3 * t, uint32_t(apart.positions.size() - 1)});
  }
  apart.triangle_material.assign(apart.triangles.size(), 0);
  out.push_back(apart);
  out.push_back(compiler::import_mesh(cgal_mesh("bunny00.off")));
  out.back().material_count = 3;
  for (uint32_t t = 0; t < out.back().triangles.size(); ++t)
    out.back().triangle_material[t] = t % 7 == 0 ? 1 + t % 2 : 0;
  return out;
}

TEST(Compile, TriangleAdjacencyFollowsItsRules) {
  for (const compiler::SourceMesh& mesh : messy_meshes()) {
    const auto expected = neighbours_by_map(mesh);
    uint64_t paired_edges = 0, open_edges = 0;
    for (const auto& k : expected)
      for (uint32_t u : k) (u == compiler::kNoTriangle ? open_edges : paired_edges)++;
    EXPECT_GT(paired_edges, 0u);
    EXPECT_GT(open_edges, 0u) << "the mesh must exercise the rules";
    for (unsigned threads : {1u, 2u, 5u}) {
      const compiler::TriangleAdjacency g = compiler::triangle_adjacency(mesh, threads);
      ASSERT_TRUE(g.neighbour == expected) << threads << " threads";
      for (uint32_t t = 0; t < g.neighbour.size(); ++t)
        for (int k = 0; k < 3; ++k) {
          const uint32_t u = g.neighbour[t][k];
          if (u == compiler::kNoTriangle) continue;
          const auto& back = g.neighbour[u];
          const int ku = int(std::find(back.begin(), back.end(), t) - back.begin());
          ASSERT_LT(ku, 3);
          ASSERT_EQ(g.perimeter[t][k], g.perimeter[u][ku]) << "one perimeter for both sides";
          ASSERT_GT(g.perimeter[t][k], 0.0);
        }
    }
  }
}

// The greedy rule run one pair at a time: every candidate pair in (perimeter, lower, higher)
// order, kept where both triangles are still free.
std::vector<uint32_t> greedy_one_by_one(const compiler::TriangleAdjacency& g) {
  struct Pair {
    double perimeter;
    uint32_t t, u;
  };
  std::vector<Pair> pairs;
  for (uint32_t t = 0; t < g.neighbour.size(); ++t)
    for (int k = 0; k < 3; ++k) {
      if (g.neighbour[t][k] != compiler::kNoTriangle && t < g.neighbour[t][k])
        pairs.push_back({g.perimeter[t][k], t, g.neighbour[t][k]});
    }
  std::sort(pairs.begin(), pairs.end(), [](const Pair& a, const Pair& b) {
    return std::tie(a.perimeter, a.t, a.u) < std::tie(b.perimeter, b.t, b.u);
  });
  std::vector<uint32_t> partner(g.neighbour.size(), compiler::kNoTriangle);
  for (const Pair& p : pairs)
    if (partner[p.t] == compiler::kNoTriangle && partner[p.u] == compiler::kNoTriangle) {
      partner[p.t] = p.u;
      partner[p.u] = p.t;
    }
  return partner;
}

// A strip of triangles whose quads grow along it: a chain of rising perimeters, where the
// greedy matching's rounds keep one pair each and the rest must go one by one.
compiler::SourceMesh rising_strip(uint32_t quads) {
  compiler::SourceMesh m;
  double x = 0;
  for (uint32_t i = 0; i <= quads; ++i) {
    m.positions.push_back({x, 0, 0});
    m.positions.push_back({x, 1, 0});
    x += 1.0 + 0.001 * i;
  }
  for (uint32_t i = 0; i < quads; ++i) {
    const uint32_t a = 2 * i, b = 2 * i + 1, c = 2 * i + 2, d = 2 * i + 3;
    m.triangles.push_back({a, c, b});
    m.triangles.push_back({b, c, d});
  }
  m.triangle_material.assign(m.triangles.size(), 0);
  return m;
}

TEST(Compile, GreedyMatchingIsTheRuleOnePairAtATime) {
  std::vector<compiler::SourceMesh> meshes = messy_meshes();
  meshes.push_back(compiler::import_mesh(cgal_mesh("armadillo.off")));
  meshes.push_back(rising_strip(5000));
  for (const compiler::SourceMesh& mesh : meshes) {
    const compiler::TriangleAdjacency g = compiler::triangle_adjacency(mesh, 2);
    const std::vector<uint32_t> expected = greedy_one_by_one(g);
    for (unsigned threads : {1u, 2u, 5u}) EXPECT_TRUE(compiler::greedy_matching(g, threads) == expected) << threads;
  }
}

// Augmenting paths keep a matching on the graph, keep every paired triangle paired, pair more,
// and do the same for any thread count.
TEST(Compile, AugmentingPathsKeepAMatchingOnTheGraph) {
  std::vector<compiler::SourceMesh> meshes = messy_meshes();
  meshes.push_back(compiler::import_mesh(cgal_mesh("fandisk_large.off")));
  for (const compiler::SourceMesh& mesh : meshes) {
    const compiler::TriangleAdjacency g = compiler::triangle_adjacency(mesh, 2);
    const std::vector<uint32_t> greedy = compiler::greedy_matching(g, 2);
    std::vector<uint32_t> one = greedy;
    compiler::augment_matching(g, one, 1);
    uint64_t before = 0, after = 0;
    for (uint32_t t = 0; t < one.size(); ++t) {
      before += greedy[t] != compiler::kNoTriangle;
      if (greedy[t] != compiler::kNoTriangle) {
        ASSERT_NE(one[t], compiler::kNoTriangle);
      }
      if (one[t] == compiler::kNoTriangle) continue;
      ++after;
      ASSERT_EQ(one[one[t]], t);
      const auto& k = g.neighbour[t];
      ASSERT_NE(std::find(k.begin(), k.end(), one[t]), k.end()) << "a pair of the graph";
    }
    EXPECT_GE(after, before);
    for (unsigned threads : {2u, 5u}) {
      std::vector<uint32_t> many = greedy;
      compiler::augment_matching(g, many, threads);
      EXPECT_TRUE(many == one) << threads << " threads";
    }
  }
}

// The pairing's primitives do not depend on the thread count.
TEST(Compile, PairingIsTheSameForEveryThreadCount) {
  const compiler::SourceMesh mesh = compiler::import_mesh(cgal_mesh("armadillo.off"));
  const compiler::QuadPairing one = compiler::pair_triangles(mesh, 1);
  for (unsigned threads : {2u, 5u}) {
    const compiler::QuadPairing many = compiler::pair_triangles(mesh, threads);
    ASSERT_EQ(many.primitives.size(), one.primitives.size());
    EXPECT_EQ(many.quads, one.quads);
    for (size_t i = 0; i < one.primitives.size(); ++i) {
      ASSERT_EQ(many.primitives[i].vertex, one.primitives[i].vertex) << i;
      ASSERT_EQ(many.primitives[i].source_triangle, one.primitives[i].source_triangle) << i;
    }
  }
}

// The "all together" generator: models side by side, each scaled to unit size, none overlapping,
// all triangles kept, and the same bytes on every run.
TEST(Compile, SideBySideScene) {
  const std::vector<std::string> inputs = {cgal_mesh("armadillo.off"), cgal_mesh("bunny00.off"),
                                           cgal_mesh("fandisk_large.off")};
  std::vector<compiler::SourceMesh> models;
  uint64_t triangles = 0;
  for (const std::string& f : inputs) {
    models.push_back(compiler::import_mesh(f));
    triangles += models.back().triangles.size();
  }
  const compiler::SourceMesh all = compiler::side_by_side(models);
  EXPECT_EQ(all.triangles.size(), triangles);
  EXPECT_EQ(all.material_count, 1u);
  // Model k occupies x in [start_k, start_k + extent_k] with extent_k <= 1 and gaps of 0.1.
  size_t first = 0;
  double previous_hi = -INFINITY;
  for (const compiler::SourceMesh& m : models) {
    double lo[3] = {INFINITY, INFINITY, INFINITY}, hi[3] = {-INFINITY, -INFINITY, -INFINITY};
    for (size_t v = first; v < first + m.positions.size(); ++v)
      for (int a = 0; a < 3; ++a)
        lo[a] = std::min(lo[a], all.positions[v][a]), hi[a] = std::max(hi[a], all.positions[v][a]);
    const double extent = std::max({hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]});
    EXPECT_NEAR(extent, 1.0, 1e-12);
    if (first > 0) {
      EXPECT_NEAR(lo[0] - previous_hi, 0.1, 1e-12);  // the gap to the previous model
    }
    EXPECT_NEAR(0.5 * (lo[1] + hi[1]), 0.0, 1e-12);
    previous_hi = hi[0];
    first += m.positions.size();
  }
  const std::string a = tmp_path("side_a.qbvh16"), b = tmp_path("side_b.qbvh16");
  compiler::CompileOptions o;
  o.threads = 2;
  write_file(compiler::compile_files(inputs, o, nullptr), a);
  o.threads = 1;
  write_file(compiler::compile_files(inputs, o, nullptr), b);
  std::ifstream fa(a, std::ios::binary), fb(b, std::ios::binary);
  const std::string ba((std::istreambuf_iterator<char>(fa)), {}), bb((std::istreambuf_iterator<char>(fb)), {});
  EXPECT_EQ(ba, bb);
  const Scene scene = Scene::load(a);
  EXPECT_EQ(scene.header().triangle_count, triangles);
  // A missing input is named.
  try {
    compiler::compile_files({inputs[0], tmp_path("no_such_model.off")}, o, nullptr);
    ADD_FAILURE() << "expected an import error";
  } catch (const std::exception& e) {
    EXPECT_NE(std::string(e.what()).find("no_such_model.off"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace qbvh16::test

namespace qbvh16::test {
namespace {

// OBJ `usemtl` groups are materials end to end: bunny00 written as OBJ with its triangles in
// two groups (by which side of the centre they lie), the pairing joins triangles of one group
// only, and every hit reports its source triangle's group.
TEST(Compile, ObjMaterialGroupsReachTheHits) {
  const compiler::SourceMesh bunny = compiler::import_mesh(cgal_mesh("bunny00.off"));
  double centre = 0;
  for (const auto& p : bunny.positions) centre += p[0] / double(bunny.positions.size());
  std::vector<uint32_t> group(bunny.triangles.size());
  const std::string obj = tmp_path("bunny_groups.obj");
  {
    std::FILE* f = std::fopen(obj.c_str(), "w");
    ASSERT_NE(f, nullptr);
    for (const auto& p : bunny.positions) std::fprintf(f, "v %.17g %.17g %.17g\n", p[0], p[1], p[2]);
    int current = -1;
    for (size_t t = 0; t < bunny.triangles.size(); ++t) {
      const auto& tri = bunny.triangles[t];
      const double x = (bunny.positions[tri[0]][0] + bunny.positions[tri[1]][0] + bunny.positions[tri[2]][0]) / 3;
      const int g = x < centre ? 0 : 1;
      if (g != current) std::fprintf(f, "usemtl %s\n", g ? "right" : "left"), current = g;
      std::fprintf(f, "f %u %u %u\n", tri[0] + 1, tri[1] + 1, tri[2] + 1);
    }
    std::fclose(f);
  }
  const compiler::SourceMesh mesh = compiler::import_mesh(obj);
  ASSERT_EQ(mesh.triangles.size(), bunny.triangles.size());
  ASSERT_EQ(mesh.material_count, 2u);
  for (auto mode : {compiler::Mode::Paper, compiler::Mode::Watertight, compiler::Mode::Float}) {
    compiler::CompileOptions o;
    o.mode = mode;
    o.keep_ids = true;
    compiler::CompileStats stats;
    const std::vector<uint8_t> bytes = compiler::compile_mesh(mesh, o, &stats);
    const Scene scene = Scene::from_bytes(bytes.data(), bytes.size(), "groups");
    ASSERT_NE(scene.material_ids(), nullptr) << "two materials are stored";
    if (mode != compiler::Mode::Float) {
      EXPECT_GT(stats.quads, mesh.triangles.size() / 3);
    }
    const uint32_t* ids = scene.source_triangle_ids();
    uint64_t seen[2] = {0, 0};
    for (uint32_t id = 0; id < scene.id_count(); ++id) {
      if (ids[id] == kInvalidId) continue;
      const uint32_t primitive = scene.view().quantized ? id / 2 : id;
      ASSERT_EQ(scene.material_ids()[primitive], mesh.triangle_material[ids[id]]) << "hit id " << id;
      ++seen[scene.material_ids()[primitive]];
    }
    EXPECT_GT(seen[0], 0u);
    EXPECT_GT(seen[1], 0u);
  }
}

}  // namespace
}  // namespace qbvh16::test

namespace qbvh16::test {
namespace {

// Subdivision as first written: one pass, midpoints numbered through a hash map in order of
// first use. The parallel pass must give the same mesh for every thread count.
compiler::SourceMesh subdivided_by_map(compiler::SourceMesh mesh) {
  std::unordered_map<uint64_t, uint32_t> midpoint;
  auto middle = [&](uint32_t a, uint32_t b) {
    const uint64_t key = a < b ? (uint64_t(a) << 32 | b) : (uint64_t(b) << 32 | a);
    const auto [it, inserted] = midpoint.emplace(key, uint32_t(mesh.positions.size()));
    if (inserted) {
      const auto p = mesh.positions[a];
      const auto q = mesh.positions[b];
      mesh.positions.push_back({0.5 * p[0] + 0.5 * q[0], 0.5 * p[1] + 0.5 * q[1], 0.5 * p[2] + 0.5 * q[2]});
    }
    return it->second;
  };
  std::vector<std::array<uint32_t, 3>> out;
  std::vector<uint32_t> material;
  for (size_t t = 0; t < mesh.triangles.size(); ++t) {
    const auto [a, b, c] = mesh.triangles[t];
    const uint32_t ab = middle(a, b), bc = middle(b, c), ca = middle(c, a);
    out.insert(out.end(), {{a, ab, ca}, {ab, b, bc}, {ca, bc, c}, {ab, bc, ca}});
    material.insert(material.end(), 4, mesh.triangle_material[t]);
  }
  mesh.triangles = out;
  mesh.triangle_material = material;
  return mesh;
}

TEST(Compile, SubdivisionNumbersMidpointsInOrderOfFirstUse) {
  std::vector<compiler::SourceMesh> meshes = messy_meshes();  // repeated corners and edges included
  meshes.push_back(compiler::import_mesh(cgal_mesh("fandisk.off")));
  for (const compiler::SourceMesh& mesh : meshes) {
    const compiler::SourceMesh expected = subdivided_by_map(subdivided_by_map(mesh));
    for (unsigned threads : {1u, 2u, 5u}) {
      compiler::SourceMesh m = mesh;
      compiler::subdivide(m, 2, threads);
      ASSERT_TRUE(m.triangles == expected.triangles) << threads << " threads";
      ASSERT_TRUE(m.positions == expected.positions) << threads << " threads";
      ASSERT_TRUE(m.triangle_material == expected.triangle_material);
    }
  }
}

// A memory limit changes how the SAH build runs, never the file: under a limit that the whole
// build would pass, the build goes in chunks (each built twice, collapse_wide_chunked) and
// gives the bytes of an unlimited compile; so do chunks forced down to a few thousand
// primitives, with several threads.
TEST(Compile, MemoryLimitGivesTheSameBytesInChunks) {
  compiler::SourceMesh mesh = compiler::import_mesh(cgal_mesh("armadillo.off"));
  compiler::subdivide(mesh, 1, 2);  // 207,552 triangles: chunks of at least 2^16 fit in it
  compiler::CompileOptions o;
  o.threads = 2;
  compiler::CompileStats whole_stats;
  const std::vector<uint8_t> whole = compiler::compile_mesh(mesh, o, &whole_stats);
  EXPECT_EQ(whole_stats.build_chunks, 1u);

  // The whole build's estimate, then the first limit below it, in steps of 1%, that needs
  // chunks (the floor allows chunks of 2^16 and up: a window of some 5 MB here).
  const compiler::QuadPairing pairing = compiler::pair_triangles(mesh, 2);
  o.memory_limit = uint64_t(1) << 40;
  const compiler::MemoryPlan unlimited = compiler::plan_memory(mesh, {}, pairing.primitives.size(), o);
  EXPECT_EQ(unlimited.chunk_primitives, 0u);
  EXPECT_LT(unlimited.peak, uint64_t(1) << 30);
  compiler::MemoryPlan limited;
  for (o.memory_limit = unlimited.peak; limited.chunk_primitives == 0;) {
    o.memory_limit -= unlimited.peak / 100;
    limited = compiler::plan_memory(mesh, {}, pairing.primitives.size(), o);
  }
  EXPECT_LT(limited.chunk_primitives, pairing.primitives.size());
  EXPECT_LE(limited.peak, o.memory_limit);
  compiler::CompileStats limited_stats;
  EXPECT_TRUE(compiler::compile_mesh(mesh, o, &limited_stats) == whole);
  EXPECT_GT(limited_stats.build_chunks, 1u);
  EXPECT_EQ(limited_stats.estimated_peak_bytes, limited.peak);

  const compiler::SourceMesh small = compiler::import_mesh(cgal_mesh("bunny00.off"));
  compiler::CompileOptions unchunked, chunked;
  chunked.build_chunk = 500;
  for (unsigned threads : {1u, 3u}) {
    unchunked.threads = chunked.threads = threads;
    compiler::CompileStats stats;
    EXPECT_TRUE(compiler::compile_mesh(small, chunked, &stats) == compiler::compile_mesh(small, unchunked, nullptr));
    EXPECT_GT(stats.build_chunks, 4u);
  }
}

// A compile that may consume its mesh frees the triangles once paired (and a framed scene's
// world copy once framed), and writes the same bytes as one that only reads it.
TEST(Compile, ConsumingTheMeshGivesTheSameBytes) {
  compiler::SourceMesh plain = compiler::import_mesh(cgal_mesh("fandisk.off"));
  compiler::SourceMesh far = plain;
  for (auto& p : far.positions) p[0] += 1e7;  // needs a scene frame
  for (const compiler::SourceMesh* mesh : {&plain, &far}) {
    compiler::CompileOptions o;
    o.memory_limit = uint64_t(1) << 36;
    compiler::CompileStats read_stats, consumed_stats;
    const std::vector<uint8_t> read = compiler::compile_mesh(*mesh, o, &read_stats);
    compiler::SourceMesh copy = *mesh;
    EXPECT_TRUE(compiler::compile_mesh(std::move(copy), o, &consumed_stats) == read);
    EXPECT_EQ(consumed_stats.triangles, read_stats.triangles);
    EXPECT_EQ(consumed_stats.framed, mesh == &far);
    // Consumed, the estimate leaves the freed triangles out.
    EXPECT_LT(consumed_stats.estimated_peak_bytes, read_stats.estimated_peak_bytes);
  }
}

// Below what a scene needs whatever the chunks, the compile stops before the work, naming the
// limit and the need; without wide nodes, where the build is never chunked, the same.
TEST(Compile, MemoryLimitBelowTheFloorIsAClearError) {
  const compiler::SourceMesh mesh = compiler::import_mesh(cgal_mesh("bunny00.off"));
  for (const compiler::NodeLayout nodes : {compiler::NodeLayout::Wide, compiler::NodeLayout::Pairs}) {
    compiler::CompileOptions o;
    o.nodes = nodes;
    o.memory_limit = 16u << 20;
    try {
      compiler::compile_mesh(mesh, o, nullptr);
      ADD_FAILURE() << "a 16 MiB limit passed";
    } catch (const compiler::WriteError& e) {
      const std::string what = e.what();
      EXPECT_NE(what.find("--memory-limit 0.02 GiB is below the"), std::string::npos) << what;
      EXPECT_NE(what.find("GiB that"), std::string::npos) << what;
    }
    o.memory_limit = uint64_t(1) << 40;
    compiler::CompileStats stats;
    EXPECT_FALSE(compiler::compile_mesh(mesh, o, &stats).empty());
    EXPECT_EQ(stats.build_chunks, 1u);
    EXPECT_GT(stats.estimated_peak_bytes, 0u);
  }
}

}  // namespace
}  // namespace qbvh16::test
