// test_util.h - shared helpers of the test suite: real meshes, compiled scenes, file surgery.
#pragma once

#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

#include "compile.h"
#include "import/import.h"
#include "qbvh16/detail/crc32.h"
#include "qbvh16/detail/file_check.h"
#include "qbvh16/detail/format.h"
#include "qbvh16/detail/intersect.h"
#include "qbvh16/detail/traverse.h"
#include "qbvh16/scene.h"

namespace qbvh16::test {

// A run of the qbvh16 program: exit code, stdout and stderr, and how long it took.
struct CliRun {
  int code;
  std::string out, err;
  double seconds;
};

inline std::string tmp_path(const std::string& name);

// With `time_limit` seconds (0: none) the program runs under timeout(1), so that a hang fails
// the case with exit code 124 instead of hanging the suite.
inline CliRun run_cli(const std::string& args, int time_limit = 0) {
  // One stderr file per call: CTest runs tests in parallel processes.
  static int calls = 0;
  const std::string err_path = tmp_path("cli_stderr." + std::to_string(getpid()) + "." + std::to_string(calls++));
  const std::string limit = time_limit > 0 ? "timeout -k 1 " + std::to_string(time_limit) + " " : "";
  const std::string cmd = limit + std::string(QBVH16_CLI) + " " + args + " 2>" + err_path;
  const auto t0 = std::chrono::steady_clock::now();
  CliRun r{};
  FILE* p = popen(cmd.c_str(), "r");
  char buf[4096];
  size_t n;
  while ((n = fread(buf, 1, sizeof buf, p)) > 0) r.out.append(buf, n);
  const int status = pclose(p);
  r.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  r.code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  {
    std::ifstream e(err_path);
    r.err.assign(std::istreambuf_iterator<char>(e), std::istreambuf_iterator<char>());
  }
  std::remove(err_path.c_str());
  return r;
}

inline std::string cgal_mesh(const std::string& name) { return std::string(QBVH16_CGAL_DATA) + "/" + name; }
inline std::string tmp_path(const std::string& name) { return std::string(QBVH16_TEST_TMP) + "/" + name; }

// The CGAL meshes of the acceptance list.
inline std::vector<std::string> acceptance_meshes() {
  return {"armadillo.off", "bunny00.off", "refined_elephant.off", "fandisk_large.off", "ChineseDragon-10kv.off"};
}

inline std::vector<uint8_t> compile_bytes(const compiler::SourceMesh& mesh, compiler::Mode mode,
                                          uint32_t leaf_size = 0, unsigned threads = 2,
                                          compiler::CompileStats* stats = nullptr) {
  compiler::CompileOptions o;
  o.mode = mode;
  o.leaf_size = leaf_size;
  o.threads = threads;
  o.source_name = "test";
  return compiler::compile_mesh(mesh, o, stats);
}

template <class T>
T read_at(const std::vector<uint8_t>& b, uint64_t offset) {
  T v;
  std::memcpy(&v, b.data() + offset, sizeof v);
  return v;
}

template <class T>
void write_at(std::vector<uint8_t>& b, uint64_t offset, const T& v) {
  std::memcpy(b.data() + offset, &v, sizeof v);
}

inline FileHeader header_of(const std::vector<uint8_t>& b) { return read_at<FileHeader>(b, 0); }

inline SectionEntry section_entry(const std::vector<uint8_t>& b, SectionType type) {
  const FileHeader h = header_of(b);
  for (uint32_t i = 0; i < h.section_count; ++i) {
    const auto e = read_at<SectionEntry>(b, sizeof(FileHeader) + i * sizeof(SectionEntry));
    if (e.type == uint32_t(type)) return e;
  }
  return SectionEntry{};
}

// After planting a change: recompute every section CRC and the header CRC, so that only the
// planted property is wrong.
inline void refresh_checksums(std::vector<uint8_t>& b) {
  FileHeader h = header_of(b);
  std::vector<SectionEntry> table(h.section_count);
  std::memcpy(table.data(), b.data() + sizeof(FileHeader), table.size() * sizeof(SectionEntry));
  for (SectionEntry& e : table)
    if (e.offset <= b.size() && e.size <= b.size() - e.offset) e.crc32 = crc32(b.data() + e.offset, e.size);
  h.header_crc = header_checksum(h, table.data(), uint32_t(table.size()));
  std::memcpy(b.data(), &h, sizeof h);
  std::memcpy(b.data() + sizeof(FileHeader), table.data(), table.size() * sizeof(SectionEntry));
}

// check_file wants an aligned image; a std::vector's buffer may not be 64-aligned.
inline FileCheck check_bytes(const std::vector<uint8_t>& b) {
  const FileBuffer copy = FileBuffer::copy(b.data(), b.size());
  FileCheck c = check_file(copy.data(), copy.size());
  c.view = SceneView{};  // it pointed into the copy
  return c;
}

// The closest hit by brute force: every triangle the file holds, decoded by Scene::triangle(),
// with the runtimes' own triangle test and tie rule, the ray moved into the file's frame as the
// runtimes do. The BVH may only prune, so a traversal must agree with this to the bit.
inline Hit brute_force(const Scene& scene, const Ray& world_ray) {
  const SceneView& v = scene.view();
  const Ray ray = ray_to_local(v, world_ray);
  Hit best{kInfinity, 0, 0, kInvalidId};
  RayPrecomp r;
  if (!prepare_ray(ray, &r)) return best;
  float tmax = ray.tmax;
  const uint64_t n = scene.id_count();
  for (uint32_t id = 0; id < n; ++id) {
    if (scene.is_absent(id)) continue;
    const Triangle t = scene.triangle(id);
    TriangleHit h;
    if (!intersect_triangle(r, t.p[0], t.p[1], t.p[2], tmax, &h)) continue;
    if (h.t < best.t || (h.t == best.t && id < best.prim)) {
      best = Hit{h.t, h.u, h.v, id};
      tmax = h.t;
    }
  }
  return hit_to_world(v, world_ray, best);
}

inline bool same_bits(const Hit& a, const Hit& b) { return std::memcmp(&a, &b, sizeof a) == 0; }

}  // namespace qbvh16::test
