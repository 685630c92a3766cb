// cracks_test.cpp - crack measurement against the source mesh: float files are closed by
// construction, paper files gap by at most their decode error, and the program reports both.
#include <gtest/gtest.h>

#include <sys/wait.h>
#include <unistd.h>

#include <cstdio>
#include <fstream>
#include <iostream>
#include <map>
#include <nlohmann/json.hpp>

#include "cracks.h"
#include "test_util.h"
#include "validate.h"

namespace qbvh16::test {
namespace {

const compiler::SourceMesh& mesh(const std::string& name) {
  static std::map<std::string, compiler::SourceMesh> cache;
  auto it = cache.find(name);
  if (it == cache.end()) it = cache.emplace(name, compiler::import_mesh(cgal_mesh(name))).first;
  return it->second;
}

struct Measured {
  validate::CrackReport cracks;
  compiler::CompileStats stats;
};

Measured measure(const compiler::SourceMesh& source, compiler::Mode mode, uint32_t leaf_size = 0,
                 const validate::CrackOptions& options = {}) {
  Measured m;
  const std::vector<uint8_t> bytes = compile_bytes(source, mode, leaf_size, 2, &m.stats);
  const Scene scene = Scene::from_bytes(bytes.data(), bytes.size(), "cracks.qbvh16");
  m.cracks = validate::measure_cracks(scene, source, options);
  return m;
}

void print(const std::string& what, const Measured& m) {
  const validate::CrackReport& c = m.cracks;
  std::cout << what << ": shared " << c.shared_vertices << ", gaps " << c.gaps << ", max_gap " << c.max_gap
            << " (max_vertex_error " << m.stats.max_vertex_error << ", match distance " << c.max_match_distance
            << "), leaks " << c.leaks << " of " << c.rays_tested << "\n";
}

void expect_closed(const std::string& what, const Measured& m) {
  print(what, m);
  EXPECT_GT(m.cracks.shared_vertices, 0u) << what;
  EXPECT_EQ(m.cracks.gaps, 0u) << what;
  EXPECT_EQ(m.cracks.max_gap, 0.0) << what;
  EXPECT_EQ(m.cracks.leaks, 0u) << what << ": " << m.cracks.to_json()["leak_examples"].dump();
  EXPECT_EQ(m.cracks.rays_tested, validate::CrackOptions{}.leak_rays) << what;
}

void expect_gaps_within_decode_error(const std::string& what, const Measured& m) {
  print(what, m);
  EXPECT_GT(m.cracks.gaps, 0u) << what;
  EXPECT_GT(m.cracks.max_gap, 0.0) << what;
  // Two copies of one vertex are each within the decode error of it.
  EXPECT_LE(m.cracks.max_gap, 2 * m.stats.max_vertex_error) << what;
  EXPECT_LE(m.cracks.max_match_distance, m.stats.max_vertex_error) << what << ": a copy matched a far vertex";
  EXPECT_NEAR(m.cracks.max_gap_relative * m.cracks.scene_diagonal, m.cracks.max_gap, 1e-12 * m.cracks.scene_diagonal);
}

TEST(Cracks, FloatFilesHaveNoGapsAndNoLeaks) {
  for (const std::string name : {"bunny00.off", "armadillo.off"})
    expect_closed(name + " float", measure(mesh(name), compiler::Mode::Float));
}

TEST(Cracks, PaperFilesGapByAtMostTwiceTheDecodeError) {
  for (const std::string name : {"bunny00.off", "armadillo.off"})
    expect_gaps_within_decode_error(name + " paper", measure(mesh(name), compiler::Mode::Paper));
}

TEST(Cracks, OneQuadPerLeafPutsEverySharedVertexInSeveralLeaves) {
  // A closed mesh, one primitive per leaf: every vertex shared by two quads lives in two leaves.
  const compiler::SourceMesh& source = mesh("elephant.off");
  const Measured paper = measure(source, compiler::Mode::Paper, 1);
  expect_gaps_within_decode_error("elephant paper leaf 1", paper);
  // Nearly every shared vertex has copies in several leaves, each decoded on its own grid.
  EXPECT_GT(paper.cracks.gaps, paper.cracks.shared_vertices / 2);
  for (const auto& e : paper.cracks.leak_examples)
    std::cout << "  leak: target (" << e.target[0] << ", " << e.target[1] << ", " << e.target[2] << ") t " << e.t
              << " prim " << e.prim << "\n";
  // The same rays (same mesh topology, same seed) against the float file find nothing.
  expect_closed("elephant float leaf 1", measure(source, compiler::Mode::Float, 1));
}

compiler::SourceMesh moved(const compiler::SourceMesh& m, double scale, double offset) {
  compiler::SourceMesh out = m;
  for (auto& p : out.positions)
    for (double& x : p) x = x * scale + offset;
  return out;
}

TEST(Cracks, FarFromTheOrigin) {
  // armadillo spans about 150 units with edges of about 1. At 1e6 a float step is 1/16: the
  // vertices still round to distinct floats. At 1e7 the step is 1 and the unscaled mesh
  // collapses in float, so there it is scaled by 10 (edges of about 10 steps).
  for (const auto& [scale, by] : {std::pair{1.0, 1e6}, std::pair{10.0, 1e7}}) {
    const compiler::SourceMesh far = moved(mesh("armadillo.off"), scale, by);
    const std::string what = "armadillo x" + std::to_string(int(scale)) + " + " + std::to_string(by);
    expect_closed(what + " float", measure(far, compiler::Mode::Float));
    expect_closed(what + " watertight", measure(far, compiler::Mode::Watertight));
    // Paper mode's leaf grids are finer than the float steps here, so most leaves decode a
    // shared vertex to the same float: gaps are rare, but never beyond the decode error.
    const Measured paper = measure(far, compiler::Mode::Paper);
    print(what + " paper", paper);
    EXPECT_LE(paper.cracks.max_gap, 2 * paper.stats.max_vertex_error) << what;
    EXPECT_LE(paper.cracks.max_match_distance, paper.stats.max_vertex_error) << what;
    EXPECT_EQ(paper.cracks.rays_tested, validate::CrackOptions{}.leak_rays) << what;
  }
}

// A closed box whose top is a fine grid and whose sides are fans of long slivers from a bottom
// corner to every vertex of the top edge: leaves of very different size share the top edge's
// vertices, and the slivers cross many leaves. The two hardest crack cases in one mesh.
compiler::SourceMesh grid_top_box(int n, double size) {
  compiler::SourceMesh m;
  auto vertex = [&](double x, double y, double z) {
    m.positions.push_back({x * size, y * size, z * size});
    return uint32_t(m.positions.size() - 1);
  };
  std::vector<uint32_t> top((n + 1) * (n + 1));
  for (int j = 0; j <= n; ++j)
    for (int i = 0; i <= n; ++i) top[j * (n + 1) + i] = vertex(double(i) / n, double(j) / n, 1.0);
  const uint32_t b00 = vertex(0, 0, 0), b10 = vertex(1, 0, 0), b11 = vertex(1, 1, 0), b01 = vertex(0, 1, 0);
  auto add = [&](uint32_t a, uint32_t b, uint32_t c) {
    // Outward winding: the normal points away from the box's centre.
    double e1[3], e2[3], nrm[3], out[3];
    for (int k = 0; k < 3; ++k) {
      e1[k] = m.positions[b][k] - m.positions[a][k];
      e2[k] = m.positions[c][k] - m.positions[a][k];
      out[k] = (m.positions[a][k] + m.positions[b][k] + m.positions[c][k]) / 3 - 0.5 * size;
    }
    nrm[0] = e1[1] * e2[2] - e1[2] * e2[1];
    nrm[1] = e1[2] * e2[0] - e1[0] * e2[2];
    nrm[2] = e1[0] * e2[1] - e1[1] * e2[0];
    if (nrm[0] * out[0] + nrm[1] * out[1] + nrm[2] * out[2] < 0) std::swap(b, c);
    m.triangles.push_back({a, b, c});
    m.triangle_material.push_back(0);
  };
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i) {
      const uint32_t v00 = top[j * (n + 1) + i], v10 = top[j * (n + 1) + i + 1];
      const uint32_t v01 = top[(j + 1) * (n + 1) + i], v11 = top[(j + 1) * (n + 1) + i + 1];
      add(v00, v10, v11);
      add(v00, v11, v01);
    }
  add(b00, b10, b11);
  add(b00, b11, b01);
  // Each side: the two bottom corners and the top edge's n + 1 vertices, fanned from one corner.
  auto side = [&](uint32_t corner0, uint32_t corner1, auto top_vertex) {
    add(corner0, corner1, top_vertex(n));
    for (int i = 0; i < n; ++i) add(corner0, top_vertex(i + 1), top_vertex(i));
  };
  side(b00, b10, [&](int i) { return top[i]; });
  side(b01, b11, [&](int i) { return top[n * (n + 1) + i]; });
  side(b00, b01, [&](int i) { return top[i * (n + 1)]; });
  side(b10, b11, [&](int i) { return top[i * (n + 1) + n]; });
  compiler::weld_positions(m);
  return m;
}

TEST(Cracks, CoarseSliversNextToAFineGrid) {
  const compiler::SourceMesh box = grid_top_box(64, 100.0);
  ASSERT_EQ(box.triangles.size(), 2u * 64 * 64 + 2 + 4 * 65);
  expect_closed("box float", measure(box, compiler::Mode::Float));
  expect_closed("box watertight", measure(box, compiler::Mode::Watertight));
  expect_gaps_within_decode_error("box paper", measure(box, compiler::Mode::Paper));
}

TEST(Cracks, WatertightUnderAnErrorBudgetIsStillClosed) {
  compiler::CompileOptions o;
  o.mode = compiler::Mode::Watertight;
  o.max_error_relative = 4e-7;
  Measured m;
  const std::vector<uint8_t> bytes = compiler::compile_mesh(mesh("armadillo.off"), o, &m.stats);
  ASSERT_GT(m.stats.wide_leaves, 0u);
  EXPECT_LE(m.stats.max_vertex_error_relative, 4e-7);
  const Scene scene = Scene::from_bytes(bytes.data(), bytes.size(), "budget.qbvh16");
  m.cracks = validate::measure_cracks(scene, mesh("armadillo.off"), {});
  expect_closed("armadillo watertight, budget 4e-7", m);
}

TEST(Cracks, DeterministicAndCountsTheRaysAskedFor) {
  validate::CrackOptions o;
  o.leak_rays = 1234;
  const Measured a = measure(mesh("elephant.off"), compiler::Mode::Paper, 1, o);
  const Measured b = measure(mesh("elephant.off"), compiler::Mode::Paper, 1, o);
  EXPECT_EQ(a.cracks.rays_tested, 1234u);
  EXPECT_EQ(a.cracks.to_json(), b.cracks.to_json());
  EXPECT_EQ(a.cracks.to_json()["matching"], "nearest source vertex");
}

validate::Report validate_with_source(const std::vector<uint8_t>& b, const compiler::SourceMesh& source,
                                     uint64_t leak_rays = 100000) {
  const FileBuffer copy = FileBuffer::copy(b.data(), b.size());  // check_file wants it aligned
  validate::CrackOptions o;
  o.leak_rays = leak_rays;
  return validate::validate_bytes(copy.data(), copy.size(), "cracks.qbvh16", source, o);
}

TEST(Cracks, WatertightFilesAreClosedAndClaimIt) {
  for (const auto& [name, leaf_size] : {std::pair{"bunny00.off", 0u}, std::pair{"elephant.off", 1u}}) {
    const validate::Report r = validate_with_source(compile_bytes(mesh(name), compiler::Mode::Watertight, leaf_size), mesh(name));
    ASSERT_TRUE(r.cracks.has_value()) << name << ": " << (r.failures.empty() ? "" : r.failures.front());
    std::cout << name << " watertight leaf " << leaf_size << ": gaps " << r.cracks->gaps << ", leaks " << r.cracks->leaks
              << " of " << r.cracks->rays_tested << "\n";
    EXPECT_TRUE(r.watertight_claimed) << name;
    EXPECT_TRUE(r.valid()) << name << ": " << r.to_json()["failures"].dump();
    EXPECT_EQ(r.cracks->gaps, 0u) << name;
    EXPECT_EQ(r.cracks->leaks, 0u) << name;
  }
}

TEST(Cracks, AWatertightFileWithAPlantedGapIsInvalid) {
  // Move one stored vertex by one lattice step: its leaf's copy no longer agrees with the other
  // leaves'. Try quads until the move keeps the vertex inside its leaf box, so that the crack
  // rule, not the box check, is what fails the file.
  const compiler::SourceMesh& source = mesh("elephant.off");
  const std::vector<uint8_t> good = compile_bytes(source, compiler::Mode::Watertight, 4);
  const SectionEntry e = section_entry(good, SectionType::QuadsQ16);
  const uint64_t quads = header_of(good).primitive_count;
  for (uint64_t q = quads / 2; q < quads / 2 + 50; ++q) {
    for (int16_t step : {int16_t(1), int16_t(-1)}) {
      std::vector<uint8_t> b = good;
      const uint64_t at = e.offset + q * sizeof(QuadQ16);
      QuadQ16 quad = read_at<QuadQ16>(b, at);
      quad.v[1][0] = int16_t(quad.v[1][0] + step);
      write_at(b, at, quad);
      refresh_checksums(b);
      const validate::Report r = validate_with_source(b, source, 2000);
      if (!r.cracks) continue;  // the box check caught it first
      std::cout << "planted at quad " << q << ": " << r.to_json()["failures"].dump() << "\n";
      EXPECT_EQ(r.exit_code(), 1) << r.to_json().dump();
      EXPECT_GT(r.cracks->gaps, 0u);
      bool named = false;
      for (const std::string& f : r.failures) named |= f.find("shared vertices decode to different points") != std::string::npos;
      EXPECT_TRUE(named) << r.to_json()["failures"].dump();
      return;
    }
  }
  FAIL() << "no quad could take the planted move inside its leaf box";
}

// --- the program ---------------------------------------------------------------------------------

CliRun run(const std::string& args) { return run_cli(args); }

TEST(Cracks, CliReportsCracksForAPaperFile) {
  const std::string file = tmp_path("cracks_bunny.qbvh16"), source = cgal_mesh("bunny00.off");
  ASSERT_EQ(run("compile " + source + " -o " + file + " --mode paper -q").code, 0);
  CliRun r = run("validate " + file + " --source " + source + " --json");
  ASSERT_EQ(r.code, 0) << r.err;  // paper mode cracks: a measurement, not a failure
  const auto j = nlohmann::json::parse(r.out);
  for (const char* key : {"gaps", "max_gap", "leaks", "rays_tested"}) EXPECT_TRUE(j.contains(key)) << key;
  EXPECT_GT(j["gaps"].get<uint64_t>(), 0u);
  EXPECT_EQ(j["rays_tested"], 100000);
  EXPECT_EQ(j["cracks"]["matching"], "nearest source vertex");
  EXPECT_EQ(j["valid"], true);

  r = run("validate " + file + " --source " + source + " --leak-rays 500");
  EXPECT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.out.find("of 500 rays leak"), std::string::npos) << r.out;

  // Without --source there is no crack section.
  r = run("validate " + file + " --json");
  EXPECT_EQ(r.code, 0);
  EXPECT_TRUE(nlohmann::json::parse(r.out)["cracks"].is_null());
}

TEST(Cracks, CliUnreadableSourceExitsTwoNamingIt) {
  const std::string file = tmp_path("cracks_elephant.qbvh16"), missing = tmp_path("cracks_missing.off");
  ASSERT_EQ(run("compile " + cgal_mesh("elephant.off") + " -o " + file + " -q").code, 0);
  const CliRun r = run("validate " + file + " --source " + missing + " --json");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find(missing), std::string::npos) << r.err;
}

}  // namespace
}  // namespace qbvh16::test
