// hostile_asset_test.cpp - an asset may read only what lies in its own folder (or a folder the
// caller allowed): every way a glTF buffer URI could name another file is refused by the
// program, fast, with a message naming the asset and the URI, and with no output file.
//
// Each case is a real attack on a real layout: a folder `asset/` holding `scene.gltf` and a
// folder `outside/` beside it holding `secret.bin`, a valid 36-byte buffer (one triangle of
// distinctive coordinates). Were the secret read, the compile would succeed and its
// coordinates would become the file's vertices (the code before this test did exactly that for
// `../outside/secret.bin`); the positive control
// (`--resource-root outside`) shows exactly that, so the refusals are not vacuous.
#include <gtest/gtest.h>

#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/un.h>
#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "test_util.h"

namespace qbvh16::test {
namespace {

namespace fs = std::filesystem;

constexpr float kSecret[9] = {1234.5f, 2345.25f, 3456.125f, -1111.5f, 2222.75f, 3333.0f, 1000.25f, -999.5f, 4444.5f};

// The program under a hard time limit: a hang (a FIFO opened for reading) fails the case.
CliRun run_limited(const std::string& args) { return run_cli(args, 10); }

std::string quote(const std::string& s) { return "'" + s + "'"; }

std::vector<char> secret_bytes() {
  std::vector<char> bytes(sizeof kSecret);
  std::memcpy(bytes.data(), kSecret, sizeof kSecret);
  return bytes;
}

bool holds_secret_bytes(const std::string& text) {
  const std::vector<char> s = secret_bytes();
  return text.find(std::string(s.begin(), s.end())) != std::string::npos;
}

void write_file(const fs::path& path, const std::vector<char>& bytes) {
  std::ofstream out(path, std::ios::binary);
  out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
}

// One triangle whose positions are buffer 0, named by `uri`, of `byte_length` bytes.
nlohmann::json triangle_gltf(const std::string& uri, uint64_t byte_length = sizeof kSecret) {
  return {{"asset", {{"version", "2.0"}}},
          {"scene", 0},
          {"scenes", {{{"nodes", {0}}}}},
          {"nodes", {{{"mesh", 0}}}},
          {"meshes", {{{"primitives", {{{"attributes", {{"POSITION", 0}}}}}}}}},
          {"accessors",
           {{{"bufferView", 0},
             {"componentType", 5126},
             {"count", 3},
             {"type", "VEC3"},
             {"min", {-1111.5, -999.5, 3333.0}},
             {"max", {1234.5, 2345.25, 4444.5}}}}},
          {"bufferViews", {{{"buffer", 0}, {"byteOffset", 0}, {"byteLength", sizeof kSecret}}}},
          {"buffers", {{{"uri", uri}, {"byteLength", byte_length}}}}};
}

// A fresh `root/asset/` and `root/outside/secret.bin`, and an empty `root/out/`.
class HostileAsset : public ::testing::Test {
 protected:
  void SetUp() override {
    root_ = fs::path(tmp_path("hostile")) / ::testing::UnitTest::GetInstance()->current_test_info()->name();
    fs::remove_all(root_);
    fs::create_directories(asset_dir());
    fs::create_directories(outside_dir());
    fs::create_directories(out_dir());
    write_file(secret(), secret_bytes());
  }
  fs::path asset_dir() const { return root_ / "asset"; }
  fs::path outside_dir() const { return root_ / "outside"; }
  fs::path out_dir() const { return root_ / "out"; }
  fs::path secret() const { return outside_dir() / "secret.bin"; }
  fs::path gltf() const { return asset_dir() / "scene.gltf"; }
  fs::path output() const { return out_dir() / "scene.qbvh16"; }

  void write_gltf(const nlohmann::json& doc) const {
    std::ofstream(gltf()) << doc.dump(1);
  }

  CliRun compile(const std::string& extra = "") const {
    return run_limited("compile " + quote(gltf().string()) + " -o " + quote(output().string()) +
                       " --mode float -q " + extra);
  }

  // The refusal every hostile URI must meet: exit 2, fast, the asset and the URI named, no
  // output or temporary file, nothing of the secret in any message; the validator's import of
  // the same asset as --source is refused too.
  void expect_refused(const std::string& uri, const std::string& why, const std::string& shown = "") const {
    SCOPED_TRACE("uri " + uri);
    const CliRun r = compile();
    EXPECT_EQ(r.code, 2) << r.err;
    EXPECT_LT(r.seconds, 1.0) << "a refusal must not wait on anything";
    EXPECT_NE(r.err.find(gltf().string()), std::string::npos) << r.err;
    EXPECT_NE(r.err.find(shown.empty() ? uri : shown), std::string::npos) << r.err;
    EXPECT_NE(r.err.find(why), std::string::npos) << r.err;
    EXPECT_FALSE(holds_secret_bytes(r.err));
    EXPECT_FALSE(holds_secret_bytes(r.out));
    EXPECT_TRUE(fs::is_empty(out_dir())) << "no output or temporary file";
    const CliRun v = run_limited("validate " + quote(tmp_path("hostile_valid.qbvh16")) + " --source " +
                              quote(gltf().string()));
    EXPECT_EQ(v.code, 2) << v.err;
    EXPECT_NE(v.err.find(gltf().string()), std::string::npos) << v.err;
  }

  void expect_refused_uri(const std::string& uri, const std::string& why) const {
    write_gltf(triangle_gltf(uri));
    expect_refused(uri, why);
  }

  // The compiled file's vertices, as decoded by the runtime (float mode stores them as is).
  std::vector<float> decoded_vertices() const {
    const Scene scene = Scene::load(output().string());
    std::vector<float> out;
    for (uint32_t id = 0; id < scene.id_count(); ++id) {
      if (scene.is_absent(id)) continue;
      const Triangle t = scene.triangle(id);
      for (int c = 0; c < 3; ++c)
        for (int a = 0; a < 3; ++a) out.push_back(t.p[c][a]);
    }
    return out;
  }

  fs::path root_;
};

bool holds_secret_coordinates(const std::vector<float>& decoded) {
  for (float s : kSecret)
    if (std::find(decoded.begin(), decoded.end(), s) == decoded.end()) return false;
  return true;
}

TEST_F(HostileAsset, ParentFolderAndDeepClimbsAreRefused) {
  expect_refused_uri("../outside/secret.bin", "leaves the asset's folder");
  std::string deep;
  for (int i = 0; i < 64; ++i) deep += "../";
  expect_refused_uri(deep + fs::relative(secret(), "/").string(), "'..'");
  expect_refused_uri("sub/../../outside/secret.bin", "leaves the asset's folder");
  expect_refused_uri("../../../../etc/passwd", "");
}

TEST_F(HostileAsset, AbsolutePathsAndSchemesAreRefused) {
  expect_refused_uri(secret().string(), "absolute path");
  expect_refused_uri("file://" + secret().string(), "scheme 'file:'");
  expect_refused_uri("FILE:" + secret().string(), "scheme 'file:'");
  expect_refused_uri("http://127.0.0.1/secret.bin", "scheme 'http:'");
  expect_refused_uri("C:/outside/secret.bin", "scheme 'c:'");
  expect_refused_uri("/dev/zero", "absolute path");
}

TEST_F(HostileAsset, EncodedClimbsAndBackslashesAreRefused) {
  expect_refused_uri("%2e%2e/outside/secret.bin", "leaves the asset's folder");
  expect_refused_uri("..%2foutside%2fsecret.bin", "leaves the asset's folder");
  expect_refused_uri("%2E%2E%2Foutside%2Fsecret.bin", "leaves the asset's folder");
  expect_refused_uri("%2f" + fs::relative(secret(), "/").string(), "absolute path");
  expect_refused_uri("..\\outside\\secret.bin", "backslash");
  expect_refused_uri("..%5coutside%5csecret.bin", "backslash");
  expect_refused_uri("secret.bin%00.png", "percent-encoding");
  expect_refused_uri("bad%zzescape.bin", "percent-encoding");
}

TEST_F(HostileAsset, SymlinksOutOfTheFolderAreRefused) {
  fs::create_symlink(secret(), asset_dir() / "link.bin");
  expect_refused_uri("link.bin", "outside the asset's folder");
  fs::create_directory_symlink(outside_dir(), asset_dir() / "dir");
  expect_refused_uri("dir/secret.bin", "outside the asset's folder");
  fs::create_symlink("/dev/zero", asset_dir() / "zero.bin");
  expect_refused_uri("zero.bin", "outside the asset's folder");
}

TEST_F(HostileAsset, LongSymlinkChainsAreRefused) {
  // 60 links, each to the next, the last to the secret: beyond the kernel's 40-link limit...
  const int n = 60;
  fs::create_symlink(secret(), asset_dir() / ("chain" + std::to_string(n)));
  for (int i = n - 1; i >= 0; --i)
    fs::create_symlink("chain" + std::to_string(i + 1), asset_dir() / ("chain" + std::to_string(i)));
  expect_refused_uri("chain0", "symbolic links");
  // ... and within it, the chain still ends outside.
  expect_refused_uri("chain" + std::to_string(n - 20), "outside the asset's folder");
  // A loop.
  fs::create_symlink("loop_b", asset_dir() / "loop_a");
  fs::create_symlink("loop_a", asset_dir() / "loop_b");
  expect_refused_uri("loop_a", "symbolic links");
}

TEST_F(HostileAsset, FifosSocketsAndDirectoriesAreRefusedWithoutBlocking) {
  ASSERT_EQ(mkfifo((asset_dir() / "fifo.bin").c_str(), 0600), 0);
  expect_refused_uri("fifo.bin", "a FIFO");
  // A FIFO reached through a symlink inside the folder.
  fs::create_symlink("fifo.bin", asset_dir() / "to_fifo.bin");
  expect_refused_uri("to_fifo.bin", "a FIFO");
  {
    const int fd = socket(AF_UNIX, SOCK_STREAM, 0);
    ASSERT_GE(fd, 0);
    sockaddr_un addr{};
    addr.sun_family = AF_UNIX;
    std::strcpy(addr.sun_path, "sock.bin");  // relative: a clone's deep path may not fit sun_path
    const fs::path here = fs::current_path();
    fs::current_path(asset_dir());
    const int bound = bind(fd, reinterpret_cast<sockaddr*>(&addr), sizeof addr);
    fs::current_path(here);
    ASSERT_EQ(bound, 0);
    expect_refused_uri("sock.bin", "a socket");
    close(fd);
  }
  fs::create_directory(asset_dir() / "folder.bin");
  expect_refused_uri("folder.bin", "a directory");
  expect_refused_uri("missing.bin", "no such file");
  // The asset itself as a FIFO: refused before it is opened.
  const fs::path fifo_asset = asset_dir() / "pipe.gltf";
  ASSERT_EQ(mkfifo(fifo_asset.c_str(), 0600), 0);
  const CliRun r = run_limited("compile " + quote(fifo_asset.string()) + " -o " + quote(output().string()) + " -q");
  EXPECT_EQ(r.code, 2) << r.err;
  EXPECT_LT(r.seconds, 1.0);
  EXPECT_NE(r.err.find("not a regular file"), std::string::npos) << r.err;
  EXPECT_TRUE(fs::is_empty(out_dir()));
}

TEST_F(HostileAsset, DeclaredLengthsAreCheckedBeforeAllocating) {
  fs::copy_file(secret(), asset_dir() / "buffer.bin");
  // A terabyte claimed by a 36-byte file, and by a data: URI of 48 characters.
  write_gltf(triangle_gltf("buffer.bin", 1000000000000ull));
  expect_refused("buffer.bin", "declares 1000000000000 bytes but the file has 36");
  const std::string data = "data:application/octet-stream;base64,AAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAA";
  write_gltf(triangle_gltf(data, 1000000000000ull));
  expect_refused(data, "declares 1000000000000 bytes but the data URI holds 36", data.substr(0, 40));
  write_gltf(triangle_gltf("data:application/octet-stream,plain-text-payload"));
  expect_refused("data:application/octet-stream,plain", "only base64");
  write_gltf(triangle_gltf("data:application/octet-stream;base64,AAAA*AAA"));
  expect_refused("data:application/octet-stream;base64,AAAA*AAA", "malformed base64");
  write_gltf(triangle_gltf("data:application/octet-stream;base64,AAAAA"));
  expect_refused("data:application/octet-stream;base64,AAAAA", "malformed base64");
}

// The refusals above are not vacuous: the same secret, allowed, becomes the file's vertices.
TEST_F(HostileAsset, ResourceRootWidensToThatFolderOnly) {
  write_gltf(triangle_gltf("../outside/secret.bin"));
  CliRun r = compile("--resource-root " + quote(outside_dir().string()));
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_TRUE(holds_secret_coordinates(decoded_vertices()));
  fs::remove(output());
  // A symlink in the asset's folder into the allowed root is fine too.
  fs::create_symlink(secret(), asset_dir() / "link.bin");
  write_gltf(triangle_gltf("link.bin"));
  r = compile("--resource-root " + quote(outside_dir().string()));
  ASSERT_EQ(r.code, 0) << r.err;
  fs::remove(output());
  // Another folder allowed does not allow this one.
  fs::create_directories(root_ / "elsewhere");
  write_gltf(triangle_gltf("../outside/secret.bin"));
  r = compile("--resource-root " + quote((root_ / "elsewhere").string()));
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("resource roots"), std::string::npos) << r.err;
  // Never everything.
  r = compile("--resource-root /");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("would let an asset read any file"), std::string::npos) << r.err;
  r = compile("--resource-root " + quote((root_ / "no-such-folder").string()));
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("no-such-folder"), std::string::npos) << r.err;
  EXPECT_TRUE(fs::is_empty(out_dir()));
}

TEST_F(HostileAsset, OrdinaryRelativeUrisStillLoad) {
  fs::create_directories(asset_dir() / "sub");
  fs::copy_file(secret(), asset_dir() / "sub" / "my buffer.bin");
  fs::create_symlink("sub/my buffer.bin", asset_dir() / "inside_link.bin");
  for (const std::string uri : {"sub/my%20buffer.bin", "./sub/my%20buffer.bin", "sub/../sub/my%20buffer.bin",
                                "sub//my%20buffer.bin", "inside_link.bin"}) {
    SCOPED_TRACE(uri);
    write_gltf(triangle_gltf(uri));
    const CliRun r = compile();
    ASSERT_EQ(r.code, 0) << r.err;
    EXPECT_TRUE(holds_secret_coordinates(decoded_vertices()));
    fs::remove(output());
  }
}

TEST_F(HostileAsset, BufferViewsCannotReachIntoAnotherBuffer) {
  // Buffers are merged into one block for tinygltf: a view past its own buffer's end must still
  // be refused rather than read the next buffer's bytes.
  fs::copy_file(secret(), asset_dir() / "a.bin");
  nlohmann::json doc = triangle_gltf("a.bin", 12);
  doc["buffers"].push_back({{"uri", "a.bin"}, {"byteLength", 36}});
  write_gltf(doc);
  const CliRun r = compile();
  EXPECT_EQ(r.code, 2) << r.err;
  EXPECT_NE(r.err.find("out of range of buffer 0"), std::string::npos) << r.err;
}

// OBJ's mtllib is never opened (materials come from usemtl alone): neither a FIFO beside the
// asset, which would block a reader, nor a file outside its folder.
TEST_F(HostileAsset, ObjMtllibIsNeverOpened) {
  ASSERT_EQ(mkfifo((asset_dir() / "materials.mtl").c_str(), 0600), 0);
  const fs::path obj = asset_dir() / "scene.obj";
  std::ofstream(obj) << "mtllib materials.mtl\nmtllib ../outside/secret.bin\nmtllib /dev/zero\n"
                        "v 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl a\nf 1 2 3\n";
  const CliRun r = run_limited("compile " + quote(obj.string()) + " -o " + quote(output().string()) + " -q");
  EXPECT_EQ(r.code, 0) << r.err;
  EXPECT_LT(r.seconds, 1.0);
  EXPECT_FALSE(holds_secret_coordinates(decoded_vertices()));
}

TEST_F(HostileAsset, Gltf1IsRefusedByName) {
  nlohmann::json doc = triangle_gltf("buffer.bin");
  doc["asset"]["version"] = "1.0";
  write_gltf(doc);
  CliRun r = compile();
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("glTF 1.0 is not supported"), std::string::npos) << r.err;
  // glTF 1.0's dictionaries, without a version.
  write_gltf({{"meshes", {{"mesh_0", {{"primitives", nlohmann::json::array()}}}}},
              {"buffers", {{"b", {{"uri", "buffer.bin"}}}}}});
  r = compile();
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("glTF 1.0 is not supported"), std::string::npos) << r.err;
  // A GLB of version 1.
  const fs::path glb = asset_dir() / "old.glb";
  const std::string json = R"({"asset":{"version":"1.0"}})";
  std::vector<char> bytes(20 + json.size());
  const uint32_t header[5] = {0x46546C67, 1, uint32_t(bytes.size()), uint32_t(json.size()), 0};
  std::memcpy(bytes.data(), header, 20);
  std::memcpy(bytes.data() + 20, json.data(), json.size());
  write_file(glb, bytes);
  r = run_limited("compile " + quote(glb.string()) + " -o " + quote(output().string()) + " -q");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("glTF 1.0 is not supported"), std::string::npos) << r.err;
  EXPECT_TRUE(fs::is_empty(out_dir()));
}

}  // namespace
}  // namespace qbvh16::test
