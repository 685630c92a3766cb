// cracks_test.cpp - crack measurement against the source mesh: float files are closed by
// construction, paper files gap by at most their decode error, and the program reports both.
#include <gtest/gtest.h>

#include <sys/wait.h>
#include <unistd.h>

#include <array>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <map>
#include <nlohmann/json.hpp>

#include "cracks.h"
#include "qbvh16/splitmix64.h"
#include "test_util.h"
#include "validate.h"

namespace qbvh16::test {
namespace {

// What the validator measures against: the mesh's positions and triangles.
validate::SourceGeometry geometry(const compiler::SourceMesh& m) { return {m.positions, m.triangles}; }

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
  m.cracks = validate::measure_cracks(scene, geometry(source), options);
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

// The index of grid_top_box's top vertex (i, j) at [j (n + 1) + i]: the weld ordered the
// vertices by first use, so they are looked up by position.
std::vector<uint32_t> top_vertices(const compiler::SourceMesh& m, int n, double size) {
  std::map<std::array<double, 3>, uint32_t> index;
  for (uint32_t v = 0; v < m.positions.size(); ++v) index[m.positions[v]] = v;
  std::vector<uint32_t> top((n + 1) * (n + 1));
  for (int j = 0; j <= n; ++j)
    for (int i = 0; i <= n; ++i) top[j * (n + 1) + i] = index.at({double(i) / n * size, double(j) / n * size, size});
  return top;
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
  ASSERT_GT(m.stats.precise_leaves, 0u);
  EXPECT_LE(m.stats.max_vertex_error_relative, 4e-7);
  const Scene scene = Scene::from_bytes(bytes.data(), bytes.size(), "budget.qbvh16");
  m.cracks = validate::measure_cracks(scene, geometry(mesh("armadillo.off")), {});
  expect_closed("armadillo watertight, budget 4e-7", m);
}

TEST(Cracks, DeterministicAndCountsTheRaysAskedFor) {
  validate::CrackOptions o;
  o.leak_rays = 1234;
  const Measured a = measure(mesh("elephant.off"), compiler::Mode::Paper, 1, o);
  const Measured b = measure(mesh("elephant.off"), compiler::Mode::Paper, 1, o);
  EXPECT_EQ(a.cracks.rays_tested, 1234u);
  EXPECT_EQ(a.cracks.to_json(), b.cracks.to_json());
  EXPECT_EQ(a.cracks.to_json()["matching"], "nearest source triangle");
}

validate::Report validate_with_source(const std::vector<uint8_t>& b, const compiler::SourceMesh& source,
                                     uint64_t leak_rays = 100000) {
  const FileBuffer copy = FileBuffer::copy(b.data(), b.size());  // check_file wants it aligned
  validate::CrackOptions o;
  o.leak_rays = leak_rays;
  return validate::validate_bytes(copy.data(), copy.size(), "cracks.qbvh16", geometry(source), o);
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

// --- sources the nearest-vertex matching got wrong, and messy sources ---------------------------

compiler::CompileStats stats_of(const compiler::SourceMesh& source, compiler::Mode mode, bool keep_ids,
                                std::vector<uint8_t>* bytes,
                                compiler::NodeLayout nodes = compiler::NodeLayout::Auto) {
  compiler::CompileOptions o;
  o.mode = mode;
  o.nodes = nodes;
  o.threads = 2;
  o.keep_ids = keep_ids;
  compiler::CompileStats stats;
  *bytes = compiler::compile_mesh(source, o, &stats);
  return stats;
}

// The top grid of grid_top_box split along `columns` into two sides that no longer share
// vertices: each vertex on a seam gets a copy `offset(j)` away (less than a lattice step, in a
// direction of its own), used by the triangles right of the seam, and the seam is zipped by a
// strip of slivers as wide as the offsets. Geometrically the surface is as closed as before; in
// index space the two copies are distinct vertices closer together than the decode error, which
// is what a CAD mesh flattened from glTF looks like (split normals and UVs, welded positions
// that differ in the last bits).
compiler::SourceMesh seamed_box(int n, double size, const std::vector<int>& columns, double offset) {
  compiler::SourceMesh m = grid_top_box(n, size);
  const std::vector<uint32_t> top = top_vertices(m, n, size);
  SplitMix64 rng{7};
  for (int column : columns) {
    const double seam_x = size * column / n;
    std::vector<uint32_t> left(n + 1), right(n + 1);
    for (int j = 0; j <= n; ++j) {
      left[j] = top[j * (n + 1) + column];
      const double z = 2 * rng.uniform() - 1, phi = 6.283185307179586 * rng.uniform(), r = std::sqrt(1 - z * z);
      const double d = (j % 2 == 0) ? offset : 1e-3 * offset;  // some far below the step, some near it
      auto p = m.positions[left[j]];
      p[0] += d * r * std::cos(phi), p[1] += d * r * std::sin(phi), p[2] += d * z;
      m.positions.push_back(p);
      right[j] = uint32_t(m.positions.size() - 1);
    }
    // Triangles right of the seam take the copies.
    std::map<std::pair<uint32_t, uint32_t>, bool> directed;  // left side's directed edges
    for (auto& t : m.triangles) {
      double cx = 0;
      for (uint32_t v : t) cx += m.positions[v][0] / 3;
      bool top = true;
      for (uint32_t v : t) top &= m.positions[v][2] == size;
      if (!top) continue;
      for (uint32_t& v : t)
        for (int j = 0; j <= n; ++j)
          if (v == left[j] && cx > seam_x) v = right[j];
      if (cx < seam_x)
        for (int k = 0; k < 3; ++k) directed[{t[k], t[(k + 1) % 3]}] = true;
    }
    for (int j = 0; j < n; ++j) {
      uint32_t a = left[j], b = left[j + 1], a2 = right[j], b2 = right[j + 1];
      if (!directed.count({a, b})) std::swap(a, b), std::swap(a2, b2);  // the left side runs a -> b
      m.triangles.push_back({b, a, a2});
      m.triangles.push_back({b, a2, b2});
      m.triangle_material.push_back(0);
      m.triangle_material.push_back(0);
    }
  }
  return m;
}

uint64_t gaps_of(const std::vector<uint8_t>& bytes, const compiler::SourceMesh& source, uint64_t* leaks = nullptr) {
  const Scene scene = Scene::from_bytes(bytes.data(), bytes.size(), "seamed.qbvh16");
  validate::CrackOptions o;
  o.leak_rays = leaks ? 100000 : 0;
  const validate::CrackReport r = validate::measure_cracks(scene, geometry(source), o);
  if (leaks) *leaks = r.leaks;
  return r.gaps;
}

// Moves stored corner `corner` of quad q by `step` lattice/grid units on `axis`; false if the
// box check then fails the file (the move left the leaf box), so that only cracks can.
bool plant_move(const std::vector<uint8_t>& good, const compiler::SourceMesh& source, uint64_t q, int corner,
                int axis, int16_t step, validate::Report* out, uint64_t leak_rays = 2000) {
  std::vector<uint8_t> b = good;
  const SectionEntry e = section_entry(good, SectionType::QuadsQ16);
  const uint64_t at = e.offset + q * sizeof(QuadQ16);
  QuadQ16 quad = read_at<QuadQ16>(b, at);
  quad.v[corner][axis] = int16_t(quad.v[corner][axis] + step);
  write_at(b, at, quad);
  refresh_checksums(b);
  *out = validate_with_source(b, source, leak_rays);
  return out->cracks.has_value();
}

// Every `every`-th quad's corner 1 moved halfway to its corner 0 (so it stays inside the leaf
// box): its first triangle shrinks and leaves a hole its neighbours do not close.
std::vector<uint8_t> with_holes(const std::vector<uint8_t>& good, uint64_t every) {
  std::vector<uint8_t> b = good;
  const SectionEntry e = section_entry(good, SectionType::QuadsQ16);
  for (uint64_t q = 0; q < header_of(good).primitive_count; q += every) {
    QuadQ16 quad = read_at<QuadQ16>(b, e.offset + q * sizeof(QuadQ16));
    for (int a = 0; a < 3; ++a) quad.v[1][a] = int16_t((int32_t(quad.v[0][a]) + quad.v[1][a]) / 2);
    write_at(b, e.offset + q * sizeof(QuadQ16), quad);
  }
  refresh_checksums(b);
  return b;
}

TEST(Cracks, NearCoincidentSourceVerticesAreNoGaps) {
  // The lattice step of the unseamed box, to put the copies closer together than it.
  const double size = 100.0;
  const int n = 48;
  std::vector<uint8_t> plain;
  const double error = stats_of(grid_top_box(n, size), compiler::Mode::Watertight, false, &plain).max_vertex_error;
  ASSERT_GT(error, 0.0);
  const compiler::SourceMesh source = seamed_box(n, size, {5, 12, 24, 31, 40}, error);

  std::vector<uint8_t> with_ids, without_ids;
  stats_of(source, compiler::Mode::Watertight, true, &with_ids);
  const compiler::CompileStats st = stats_of(source, compiler::Mode::Watertight, false, &without_ids);
  uint64_t leaks_with = 0, leaks_without = 0;
  const uint64_t gaps_with = gaps_of(with_ids, source, &leaks_with);
  const uint64_t gaps_without = gaps_of(without_ids, source, &leaks_without);
  std::cout << "seamed box watertight (error " << st.max_vertex_error << ", copies " << error
            << " apart): gaps with ids " << gaps_with << ", without " << gaps_without << "; leaks " << leaks_with
            << " / " << leaks_without << "\n";
  EXPECT_EQ(gaps_with, 0u);
  EXPECT_EQ(gaps_without, 0u) << "near-coincident source vertices taken for one another";
  EXPECT_EQ(leaks_with, 0u);
  EXPECT_EQ(leaks_without, 0u);
  const validate::Report r = validate_with_source(without_ids, source);
  ASSERT_TRUE(r.cracks.has_value());
  EXPECT_TRUE(r.valid()) << r.to_json()["failures"].dump();

  // Paper mode really gaps: without ids the validator finds the gaps the ids show, no more.
  stats_of(source, compiler::Mode::Paper, true, &with_ids);
  stats_of(source, compiler::Mode::Paper, false, &without_ids);
  const uint64_t paper_with = gaps_of(with_ids, source), paper_without = gaps_of(without_ids, source);
  std::cout << "seamed box paper: gaps with ids " << paper_with << ", without " << paper_without << "\n";
  EXPECT_GT(paper_with, 0u);
  EXPECT_EQ(paper_without, paper_with);

  // A real gap in the watertight file still fails it.
  stats_of(source, compiler::Mode::Watertight, false, &without_ids);
  const uint64_t quads = header_of(without_ids).primitive_count;
  for (uint64_t q = quads / 2; q < quads; ++q)
    for (int16_t step : {int16_t(1), int16_t(-1)}) {
      validate::Report planted;
      if (!plant_move(without_ids, source, q, 1, 0, step, &planted)) continue;
      std::cout << "planted at quad " << q << ": " << planted.to_json()["failures"].dump() << "\n";
      EXPECT_EQ(planted.exit_code(), 1);
      EXPECT_GT(planted.cracks->gaps, 0u);
      return;
    }
  FAIL() << "no quad could take the planted move inside its leaf box";
}

// A closed box (grid_top_box) with messy faces on its top, the way real OBJ files carry them.
enum class Mess { RepeatedCycle, SameTriangleTwice, QuadAndItsTriangles, Slivers };

compiler::SourceMesh messy_box(Mess mess, int n, double size, double sliver_width) {
  compiler::SourceMesh m = grid_top_box(n, size);
  const std::vector<uint32_t> top_vertex = top_vertices(m, n, size);
  auto top = [&](int i, int j) { return top_vertex[j * (n + 1) + i]; };
  auto add = [&](uint32_t a, uint32_t b, uint32_t c) {
    m.triangles.push_back({a, b, c});
    m.triangle_material.push_back(0);
  };
  // The top's squares come first: square (i, j) is triangles 2 (j n + i) and 2 (j n + i) + 1,
  // (v00, v10, v11) and (v00, v11, v01).
  auto square = [&](int i, int j) { return size_t(2 * (j * n + i)); };
  for (int j = 1; j < n - 1; j += 3)
    for (int i = 1 + (j % 2); i < n - 1; i += 4) {
      const uint32_t v00 = top(i, j), v10 = top(i + 1, j), v11 = top(i + 1, j + 1), v01 = top(i, j + 1);
      const size_t s = square(i, j);
      switch (mess) {
        case Mess::RepeatedCycle: {
          // "f v00 v10 v11 v01 v00 v10 v11 v01", fanned around its first corner: the square
          // twice, plus two triangles that repeat an index.
          const uint32_t cycle[8] = {v00, v10, v11, v01, v00, v10, v11, v01};
          m.triangles[s] = {cycle[0], cycle[1], cycle[2]};
          m.triangles[s + 1] = {cycle[0], cycle[2], cycle[3]};
          for (int k = 3; k < 7; ++k) add(cycle[0], cycle[k], cycle[k + 1]);
          break;
        }
        case Mess::SameTriangleTwice:
          add(v00, v10, v11);
          break;
        case Mess::QuadAndItsTriangles:  // "f v00 v10 v11 v01", then "f v00 v10 v11" and "f v00 v11 v01"
          add(v00, v10, v11);
          add(v00, v11, v01);
          break;
        case Mess::Slivers: {
          // A point just off the diagonal v00-v11 splits (v00, v10, v11) in two and leaves a
          // sliver (v00, v11, p) between the halves and (v00, v11, v01).
          std::array<double, 3> p;
          for (int a = 0; a < 3; ++a) p[a] = 0.5 * (m.positions[v00][a] + m.positions[v11][a]);
          p[0] += sliver_width * ((i + j) % 2 ? 1 : 0.001);  // toward v10: inside (v00, v10, v11)
          p[1] -= sliver_width * ((i + j) % 2 ? 1 : 0.001);
          m.positions.push_back(p);
          const uint32_t pv = uint32_t(m.positions.size() - 1);
          m.triangles[s] = {v00, v10, pv};
          add(pv, v10, v11);
          add(v00, pv, v11);  // the sliver
          break;
        }
      }
    }
  // The same mess as pieces of their own above the box (a stray face of an OBJ file): there
  // their edges and corners are no longer shared with a closed surface, and the doubled faces
  // make them look interior to the topology.
  for (int k = 0; k < 12; ++k) {
    const double s = size * (0.05 + 0.02 * k), x0 = size * (0.1 + 0.07 * k), z0 = size * (1.3 + 0.05 * k);
    auto vertex = [&](double x, double y, double tilt) {
      m.positions.push_back({x0 + s * x, size * 0.3 + s * y, z0 + s * tilt});
      return uint32_t(m.positions.size() - 1);
    };
    const uint32_t a = vertex(0, 0, 0), b = vertex(1, 0.1, 0.2 * k / 12), c = vertex(1.1, 1, 0.3), d = vertex(0, 0.9, 0.1);
    switch (mess) {
      case Mess::RepeatedCycle: {
        const uint32_t cycle[8] = {a, b, c, d, a, b, c, d};
        for (int i = 1; i < 7; ++i)  // fanned; odd pieces without the triangles that repeat an index
          if (k % 2 == 0 || (cycle[i] != a && cycle[i + 1] != a)) add(cycle[0], cycle[i], cycle[i + 1]);
        break;
      }
      case Mess::SameTriangleTwice:
        add(a, b, c);
        if (k % 2 == 0) add(a, b, c); else add(a, c, b);  // the second with either winding
        break;
      case Mess::QuadAndItsTriangles:
        add(a, b, c), add(a, c, d);
        if (k % 2 == 0) add(a, b, c), add(a, c, d); else add(a, b, d), add(b, c, d);  // either diagonal
        break;
      case Mess::Slivers: {
        // A sliver twice, and a fan of slivers around a of which every edge is shared.
        std::array<double, 3> p = m.positions[a];
        for (int ax = 0; ax < 3; ++ax) p[ax] = 0.5 * (m.positions[a][ax] + m.positions[c][ax]);
        p[2] += sliver_width;
        m.positions.push_back(p);
        const uint32_t pv = uint32_t(m.positions.size() - 1);
        add(a, pv, c), add(a, pv, c);
        add(a, b, c), add(a, c, pv), add(a, pv, b), add(b, pv, c);  // a flat tetrahedron
        break;
      }
    }
  }
  return m;
}

const char* mess_name(Mess mess) {
  switch (mess) {
    case Mess::RepeatedCycle: return "repeated cycle";
    case Mess::SameTriangleTwice: return "same triangle twice";
    case Mess::QuadAndItsTriangles: return "quad and its own triangles";
    case Mess::Slivers: return "slivers";
  }
  return "";
}

TEST(Cracks, MessySourcesAreNoLeaks) {
  const int n = 24;
  const double size = 100.0;
  std::vector<uint8_t> plain;
  const double error = stats_of(grid_top_box(n, size), compiler::Mode::Watertight, false, &plain).max_vertex_error;
  for (compiler::NodeLayout nodes : {compiler::NodeLayout::Wide, compiler::NodeLayout::Pairs})
    for (Mess mess : {Mess::RepeatedCycle, Mess::SameTriangleTwice, Mess::QuadAndItsTriangles, Mess::Slivers})
      for (double width : mess == Mess::Slivers ? std::vector<double>{1e-9 * size, 0.3 * error, 3 * error, 30 * error}
                                                 : std::vector<double>{0}) {
        const compiler::SourceMesh source = messy_box(mess, n, size, width);
        const std::string what = std::string(nodes == compiler::NodeLayout::Wide ? "wide, " : "pairs, ") +
                                 mess_name(mess) + (width > 0 ? " width " + std::to_string(width) : "");
        std::vector<uint8_t> bytes;
        stats_of(source, compiler::Mode::Watertight, false, &bytes, nodes);
        const validate::Report r = validate_with_source(bytes, source);
        ASSERT_TRUE(r.cracks.has_value()) << what;
        std::cout << what << ": gaps " << r.cracks->gaps << ", leaks " << r.cracks->leaks << " of "
                  << r.cracks->rays_tested << "\n";
        EXPECT_TRUE(r.valid()) << what << ": " << r.to_json()["failures"].dump();
        EXPECT_EQ(r.cracks->gaps, 0u) << what;
        EXPECT_EQ(r.cracks->leaks, 0u) << what << ": " << r.cracks->to_json()["leak_examples"].dump();
        EXPECT_GT(r.cracks->rays_tested, validate::CrackOptions{}.leak_rays / 2) << what;

        // The same rays still see real cracks: holes where every 7th quad lost a triangle.
        const validate::Report holed = validate_with_source(with_holes(bytes, 7), source);
        ASSERT_TRUE(holed.cracks.has_value()) << what << ": " << holed.to_json()["failures"].dump();
        std::cout << "  with holes: gaps " << holed.cracks->gaps << ", leaks " << holed.cracks->leaks << "\n";
        EXPECT_GT(holed.cracks->leaks, 0u) << what;
        EXPECT_EQ(holed.exit_code(), 1) << what;
      }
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
  EXPECT_EQ(j["cracks"]["matching"], "nearest source triangle");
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
