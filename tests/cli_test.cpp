// cli_test.cpp - the qbvh16 program end to end, as a build pipeline would drive it: exit codes,
// JSON on stdout, errors naming the file, and no output file when a command fails.
#include <gtest/gtest.h>

#include <sys/wait.h>
#include <unistd.h>

#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <utility>

#include "qbvh16/npy.h"
#include "test_util.h"

namespace qbvh16::test {
namespace {

namespace fs = std::filesystem;

CliRun run(const std::string& args) { return run_cli(args); }

std::vector<uint8_t> read_bytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::vector<uint8_t>((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

TEST(Cli, CompileValidateInfoRaysTraceRender) {
  const std::string out = tmp_path("cli_bunny.qbvh16");
  fs::remove(out);
  CliRun r = run("compile " + cgal_mesh("bunny00.off") + " -o " + out + " --json --threads 2");
  ASSERT_EQ(r.code, 0) << r.err;
  const auto stats = nlohmann::json::parse(r.out);
  for (const char* key :
       {"triangles", "quads", "lone_triangles", "nodes", "leaves", "sah_cost", "bytes_total", "bytes_per_triangle",
        "bytes_by_section", "max_vertex_error", "max_vertex_error_relative", "seconds"})
    EXPECT_TRUE(stats.contains(key)) << key;
  EXPECT_EQ(stats["triangles"], 75408);
  EXPECT_EQ(stats["bytes_total"].get<uint64_t>(), fs::file_size(out));

  r = run("validate " + out + " --json");
  EXPECT_EQ(r.code, 0) << r.err;
  EXPECT_EQ(nlohmann::json::parse(r.out)["valid"], true);

  r = run("info " + out + " --json");
  ASSERT_EQ(r.code, 0) << r.err;
  const auto info = nlohmann::json::parse(r.out);
  EXPECT_EQ(info["mode"], "watertight") << "the default mode";
  EXPECT_EQ(info["triangles"], 75408);
  EXPECT_GE(info["sections"].size(), 4u);

  const std::string rays = tmp_path("cli_rays.npy"), hits = tmp_path("cli_hits.npy");
  ASSERT_EQ(run("rays " + out + " --kind random --count 20000 -o " + rays).code, 0);
  r = run("trace " + out + " --rays " + rays + " --out " + hits + " --threads 2");
  ASSERT_EQ(r.code, 0) << r.err;
  // The program's hits are the library's hits.
  const Scene scene = Scene::load(out);
  const std::vector<Ray> ray_list = read_rays_npy(rays);
  std::vector<Hit> expected(ray_list.size());
  scene.trace(ray_list.data(), expected.data(), ray_list.size(), false, 1);
  const std::vector<Hit> got = parse_hits_npy(read_bytes(hits), hits);
  ASSERT_EQ(got.size(), expected.size());
  EXPECT_EQ(std::memcmp(got.data(), expected.data(), got.size() * sizeof(Hit)), 0);
  ASSERT_EQ(run("trace " + out + " --any-hit --rays " + rays + " --out " + hits).code, 0);

  const std::string png = tmp_path("cli_bunny.png"), exr = tmp_path("cli_bunny.exr");
  ASSERT_EQ(run("render " + out + " -o " + png + " --width 160 --height 120").code, 0);
  ASSERT_EQ(run("render " + out + " -o " + exr + " --width 160 --height 120").code, 0);
  const std::vector<uint8_t> p = read_bytes(png), e = read_bytes(exr);
  ASSERT_GT(p.size(), 8u);
  EXPECT_EQ(std::memcmp(p.data(), "\x89PNG\r\n\x1a\n", 8), 0);
  ASSERT_GT(e.size(), 4u);
  EXPECT_EQ(std::memcmp(e.data(), "\x76\x2f\x31\x01", 4), 0);
}

// The camera of `rays` and `render` frames a scene of any size: a bunny scaled to 1e30, to
// 1e-30 and to denormal 1e-39 (all stored in a scene frame) shows the same pixels as at 1.
TEST(Cli, CameraRaysSeeScenesOfAnySize) {
  const compiler::SourceMesh bunny = compiler::import_mesh(cgal_mesh("bunny00.off"));
  auto hit_pixels = [&](double scale) {
    const std::string obj = tmp_path("cli_scaled.obj"), file = tmp_path("cli_scaled.qbvh16");
    const std::string rays = tmp_path("cli_scaled_rays.npy"), hits = tmp_path("cli_scaled_hits.npy");
    {
      std::ofstream f(obj);
      f.precision(17);
      for (const auto& p : bunny.positions)
        f << "v " << p[0] * scale << " " << p[1] * scale << " " << p[2] * scale << "\n";
      for (const auto& t : bunny.triangles) f << "f " << t[0] + 1 << " " << t[1] + 1 << " " << t[2] + 1 << "\n";
    }
    EXPECT_EQ(run("compile " + obj + " -o " + file + " -q").code, 0);
    EXPECT_EQ(run("rays " + file + " --kind camera --width 80 --height 60 -o " + rays + " -q").code, 0);
    EXPECT_EQ(run("trace " + file + " --rays " + rays + " --out " + hits + " -q").code, 0);
    size_t n = 0;
    for (const Hit& h : parse_hits_npy(read_bytes(hits), hits)) n += h.prim != kInvalidId;
    return n;
  };
  const size_t unit = hit_pixels(1.0);
  EXPECT_GT(unit, 80u * 60u / 10);
  for (double scale : {1e30, 1e-30, 1e-39}) {
    const size_t n = hit_pixels(scale);
    EXPECT_NEAR(double(n), double(unit), 0.01 * double(unit)) << "scale " << scale;
  }
}

TEST(Cli, OutputIsTheSameForEveryThreadCount) {
  const std::string a = tmp_path("cli_t1.qbvh16"), b = tmp_path("cli_t2.qbvh16");
  ASSERT_EQ(run("compile " + cgal_mesh("armadillo.off") + " -o " + a + " --threads 1 -q").code, 0);
  ASSERT_EQ(run("compile " + cgal_mesh("armadillo.off") + " -o " + b + " --threads 2 -q").code, 0);
  EXPECT_EQ(read_bytes(a), read_bytes(b));
}

// Precise leaves (32-bit offsets under an error budget) were called wide leaves; the JSON keeps
// the earlier keys with the same values, for scripts that read them.
TEST(Cli, PreciseLeafStatisticsKeepTheirEarlierKeys) {
  const std::string out = tmp_path("cli_precise.qbvh16");
  CliRun r = run("compile " + cgal_mesh("bunny00.off") + " -o " + out + " --max-error-relative 1e-6 --json");
  ASSERT_EQ(r.code, 0) << r.err;
  const auto stats = nlohmann::json::parse(r.out);
  EXPECT_GT(stats["precise_leaves"].get<uint64_t>(), 0u) << "the budget should force some leaves precise";
  EXPECT_EQ(stats["wide_leaves"], stats["precise_leaves"]);
  EXPECT_EQ(stats["wide_bytes"], stats["precise_bytes"]);
  const auto& sections = stats["bytes_by_section"];
  EXPECT_EQ(stats["precise_bytes"].get<uint64_t>(),
            sections["LeafWideBegin"].get<uint64_t>() + sections["QuadsHigh16"].get<uint64_t>());
}

// Clustered leaves: `compile --json` and `info --json` count the same distinct vertices, and
// the parts info gives (vertex and index streams, headers, nodes) fit in the file's bytes.
TEST(Cli, ClusteredFileStatisticsAndInfoAgree) {
  const std::string out = tmp_path("cli_clusters.qbvh16");
  CliRun r = run("compile " + cgal_mesh("bunny00.off") + " -o " + out + " --leaves clusters --json");
  ASSERT_EQ(r.code, 0) << r.err;
  const auto stats = nlohmann::json::parse(r.out);
  r = run("info " + out + " --json");
  ASSERT_EQ(r.code, 0) << r.err;
  const auto info = nlohmann::json::parse(r.out);
  EXPECT_EQ(info["version"], "1.4");
  ASSERT_TRUE(info.contains("clusters"));
  const auto& c = info["clusters"];
  EXPECT_EQ(c["vertices"], stats["clusters"]["vertices"]);
  EXPECT_EQ(c["clusters"], info["leaves"]);
  const double parts = c["vertex_bytes"].get<double>() + c["index_bytes"].get<double>() +
                       c["header_bytes"].get<double>() + c["node_bytes"].get<double>();
  EXPECT_LE(parts, info["bytes_total"].get<double>());
  EXPECT_GT(parts, 0.9 * info["bytes_total"].get<double>()) << "the parts are nearly all of the file";
  const auto& sections = stats["bytes_by_section"];
  EXPECT_LE(c["vertex_bytes"].get<double>() + c["index_bytes"].get<double>(), sections["ClusterData"].get<double>());
}

// Every kind of bad input the issue lists, through the program as a pipeline step runs it:
// exit 2, the file and the problem named on stderr, no output file and no temporary left.
TEST(Cli, EveryBadInputFormatFailsCleanly) {
  struct Bad {
    std::string name, bytes, problem;
  };
  auto glb = [](uint32_t magic, uint32_t length_delta) {
    const std::string json = R"({"asset":{"version":"2.0"}})";
    const std::string padded = json + std::string((4 - json.size() % 4) % 4, ' ');
    std::string b(12 + 8 + padded.size(), '\0');
    const uint32_t header[3] = {magic, 2, uint32_t(b.size()) - length_delta};
    const uint32_t chunk[2] = {uint32_t(padded.size()), 0x4E4F534Au};
    std::memcpy(&b[0], header, 12);
    std::memcpy(&b[12], chunk, 8);
    std::memcpy(&b[20], padded.data(), padded.size());
    return b;
  };
  const std::vector<Bad> cases = {
      {"empty.obj", "", "empty"},
      {"empty.ply", "", "empty"},
      {"empty.off", "", "empty"},
      {"empty.stl", "", "empty"},
      {"empty.gltf", "", "empty"},
      {"empty.glb", "", "empty"},
      {"empty.drc", "", "empty"},
      {"magic.ply", "plx\nformat ascii 1.0\nend_header\n", "not a PLY file"},
      {"magic.off", "OFX\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n", "not an OFF file"},
      {"magic.glb", glb(0x46544C58u, 0), "not a GLB file"},
      {"magic.drc", "NOTDRACO123456789", "Draco"},
      {"length.glb", glb(0x46546C67u, 4), "length field"},
      {"truncated.off", "OFF\n100 50 0\n0 0 0\n", "truncated"},
      {"truncated.gltf", R"({"asset":{"version":"2.0"},"buffers":[)", "JSON"},
      {"zero.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 0 1 2\n", "vertex"},
      {"range.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n", "vertex"},
      {"negative.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf -1 -2 -9\n", "vertex"},
      {"two.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n2 0 1\n", "3"},
      {"nan.obj", "v 0 0 0\nv 1 nan 0\nv 0 1 0\nf 1 2 3\n", "non-finite"},
      {"inf.obj", "v 0 0 0\nv 1 -inf 0\nv 0 1 0\nf 1 2 3\n", "non-finite"},
      {"huge.obj", "v 0 0 0\nv 1e39 0 0\nv 0 1 0\nf 1 2 3\n", "float range"},
  };
  const std::string out = tmp_path("cli_bad_out.qbvh16");
  for (const Bad& bad : cases) {
    const std::string path = tmp_path("cli_bad_" + bad.name);
    {
      std::ofstream f(path, std::ios::binary);
      f << bad.bytes;
    }
    fs::remove(out);
    const CliRun r = run("compile " + path + " -o " + out);
    EXPECT_EQ(r.code, 2) << bad.name;
    EXPECT_NE(r.err.find(path), std::string::npos) << bad.name << ": " << r.err;
    EXPECT_NE(r.err.find(bad.problem), std::string::npos) << bad.name << ": " << r.err;
    EXPECT_FALSE(fs::exists(out)) << bad.name;
    EXPECT_FALSE(fs::exists(out + ".tmp-qbvh16")) << bad.name;
  }
}

TEST(Cli, BadInputNamesTheFileExitsTwoAndWritesNothing) {
  const std::string out = tmp_path("cli_never.qbvh16");
  fs::remove(out);
  const std::string bad = tmp_path("cli_truncated.off");
  {
    std::ofstream f(bad);
    f << "OFF\n100 50 0\n0 0 0\n";
  }
  for (const std::string& input : {bad, tmp_path("cli_missing.obj")}) {
    const CliRun r = run("compile " + input + " -o " + out);
    EXPECT_EQ(r.code, 2);
    EXPECT_NE(r.err.find(input), std::string::npos) << r.err;
    EXPECT_FALSE(fs::exists(out));
    EXPECT_FALSE(fs::exists(out + ".tmp-qbvh16"));
  }
  EXPECT_EQ(run("compile " + cgal_mesh("bunny00.off") + " -o " + out + " --leaf-size 33").code, 2);
  EXPECT_FALSE(fs::exists(out));
  // A memory limit below what the scene needs, and one that is not a size.
  CliRun limit = run("compile " + cgal_mesh("bunny00.off") + " -o " + out + " --memory-limit 1M");
  EXPECT_EQ(limit.code, 2);
  EXPECT_NE(limit.err.find(cgal_mesh("bunny00.off")), std::string::npos) << limit.err;
  EXPECT_NE(limit.err.find("--memory-limit 0.00 GiB is below"), std::string::npos) << limit.err;
  EXPECT_FALSE(fs::exists(out));
  for (const char* size : {"12X", "G", "-1G", "0"}) {
    limit = run("compile " + cgal_mesh("bunny00.off") + " -o " + out + " --memory-limit " + size);
    EXPECT_EQ(limit.code, 2) << size;
    EXPECT_NE(limit.err.find("is not a size"), std::string::npos) << limit.err;
    EXPECT_FALSE(fs::exists(out));
  }
  EXPECT_EQ(run("compile " + cgal_mesh("bunny00.off") + " -o " + out + " -q --memory-limit 1.5G").code, 0);
  EXPECT_TRUE(fs::exists(out));
  fs::remove(out);

  // A damaged file: validate says invalid (1); trace refuses it (2); garbage is unusable (2).
  const std::string good = tmp_path("cli_damaged.qbvh16");
  ASSERT_EQ(run("compile " + cgal_mesh("fandisk.off") + " -o " + good + " -q").code, 0);
  std::vector<uint8_t> bytes = read_bytes(good);
  bytes[bytes.size() / 2] ^= 0x40;
  std::ofstream(good, std::ios::binary)
      .write(reinterpret_cast<const char*>(bytes.data()), std::streamsize(bytes.size()));
  CliRun r = run("validate " + good + " --json");
  EXPECT_EQ(r.code, 1);
  EXPECT_EQ(nlohmann::json::parse(r.out)["valid"], false);
  EXPECT_FALSE(nlohmann::json::parse(r.out)["failures"].empty());
  const std::string rays = tmp_path("cli_rays_bad.npy");
  std::ofstream(rays) << "not an npy file";
  r = run("info " + good);
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find(good), std::string::npos);
  EXPECT_NE(r.err.find("checksum mismatch"), std::string::npos) << r.err;
  r = run("validate " + rays);
  EXPECT_EQ(r.code, 2);
  // Rays that are not (N, 8) float32.
  ASSERT_EQ(run("compile " + cgal_mesh("fandisk.off") + " -o " + good + " -q").code, 0);
  r = run("trace " + good + " --rays " + rays + " --out " + tmp_path("cli_hits_never.npy"));
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find(rays), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(tmp_path("cli_hits_never.npy")));
}

TEST(Cli, DashMeansStandardInputAndOutput) {
  const std::string cli = QBVH16_CLI;
  // compile to stdout, piped into info and validate reading stdin
  CliRun r = run("compile " + cgal_mesh("fandisk.off") + " -o - | " + cli + " info - --json");
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_EQ(nlohmann::json::parse(r.out)["triangles"], 12946);
  r = run("compile " + cgal_mesh("fandisk.off") + " -o - | " + cli + " validate - --json");
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_EQ(nlohmann::json::parse(r.out)["valid"], true);
  // rays to stdout, piped into trace, hits to stdout: the same bytes as through files
  const std::string scene = tmp_path("cli_dash.qbvh16"), rays = tmp_path("cli_dash_rays.npy"),
                    hits = tmp_path("cli_dash_hits.npy");
  ASSERT_EQ(run("compile " + cgal_mesh("fandisk.off") + " -o " + scene + " -q").code, 0);
  ASSERT_EQ(run("rays " + scene + " --kind random --count 5000 -o " + rays + " -q").code, 0);
  ASSERT_EQ(run("trace " + scene + " --rays " + rays + " --out " + hits + " -q").code, 0);
  r = run("rays " + scene + " --kind random --count 5000 -o - -q | " + cli + " trace " + scene +
          " --rays - --out - -q");
  ASSERT_EQ(r.code, 0) << r.err;
  const std::vector<uint8_t> expected = read_bytes(hits);
  EXPECT_EQ(std::vector<uint8_t>(r.out.begin(), r.out.end()), expected);
  // both on stdout is refused
  EXPECT_EQ(run("compile " + cgal_mesh("fandisk.off") + " -o - --json").code, 2);
}

// Wide nodes (format 1.3) through the program: compiled, described, validated and traced like
// any file; the options they cannot take are refused by name, leaving no output.
TEST(Cli, WideNodesCompileInfoValidateAndRefuseWhatTheyCannotHold) {
  const std::string mesh = cgal_mesh("fandisk.off"), out = tmp_path("cli_wide.qbvh16");
  std::remove(out.c_str());
  ASSERT_EQ(run("compile " + mesh + " -o " + out + " --nodes wide -q").code, 0);
  const CliRun info = run("info " + out + " --json");
  ASSERT_EQ(info.code, 0) << info.err;
  const nlohmann::json j = nlohmann::json::parse(info.out);
  EXPECT_EQ(j["version"], "1.3");
  EXPECT_EQ(j["tree"], "wide");
  EXPECT_GT(j["wide_nodes"].get<uint64_t>(), 0u);
  EXPECT_FALSE(j.contains("node_pairs"));
  EXPECT_EQ(j["metadata"]["node_width"], 8);
  const CliRun valid = run("validate " + out + " --source " + mesh + " -q");
  EXPECT_EQ(valid.code, 0) << valid.out << valid.err;
  const std::string rays = tmp_path("cli_wide.rays.npy"), hits = tmp_path("cli_wide.hits.npy");
  ASSERT_EQ(run("rays " + out + " --kind diffuse --count 20000 -o " + rays + " -q").code, 0);
  EXPECT_EQ(run("trace " + out + " --rays " + rays + " --out " + hits + " --threads 2 -q").code, 0);
  // Each refusal and what its message must name.
  const std::pair<std::string, std::string> refusals[] = {{"--nodes wide --mode paper", "need --mode watertight"},
                                                          {"--nodes wide --mode float", "need --mode watertight"},
                                                          {"--nodes wide --leaf-size 17", "a leaf holds 1..16 quads"},
                                                          {"--nodes wide --node-width 9", "--node-width"},
                                                          {"--nodes ternary", "--nodes"}};
  for (const auto& [bad, says] : refusals) {
    const std::string refused = tmp_path("cli_wide_refused.qbvh16");
    std::remove(refused.c_str());
    const CliRun r = run("compile " + mesh + " -o " + refused + " " + bad);
    EXPECT_EQ(r.code, 2) << bad;
    EXPECT_FALSE(std::ifstream(refused).good()) << bad << ": left an output file";
    EXPECT_NE(r.err.find(says), std::string::npos) << bad << ": " << r.err;
  }
}

TEST(Cli, UsageErrorsAndHelp) {
  EXPECT_EQ(run("").code, 2);
  EXPECT_EQ(run("frobnicate").code, 2);
  EXPECT_EQ(run("compile").code, 2);
  const CliRun help = run("compile --help");
  EXPECT_EQ(help.code, 0);
  EXPECT_NE(help.out.find("--leaf-size"), std::string::npos);
  const CliRun version = run("--version");
  EXPECT_EQ(version.code, 0);
  EXPECT_NE(version.out.find("qbvh16 1."), std::string::npos);
}

}  // namespace
}  // namespace qbvh16::test
