// mapped_file_test.cpp - the CUDA runtime's host side without a GPU: the file map its loader
// checks and uploads from (runtime-cuda/src/mapped_file.h), and the host-memory bound that
// makes a file larger than host memory loadable. The upload itself is proven on the GPU
// machine (tests/gpu/gpu_load_bound.cu).
#include <sys/resource.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <fstream>
#include <iterator>
#include <new>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "mapped_file.h"
#include "qbvh16/detail/file_check.h"
#include "qbvh16/scene.h"
#include "test_util.h"

namespace qbvh16::test {
namespace {

using cuda::MappedFile;

// A field of /proc/self/status ("VmRSS", "VmData"), in bytes.
uint64_t status_bytes(const std::string& field) {
  std::ifstream in("/proc/self/status");
  std::string line;
  while (std::getline(in, line))
    if (line.rfind(field + ":", 0) == 0) return std::stoull(line.substr(field.size() + 1)) * 1024;
  ADD_FAILURE() << "no " << field << " in /proc/self/status";
  return 0;
}

std::vector<uint8_t> read_all(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

// A float-mode armadillo at 832k triangles, about 50 MB: larger than the allowances below,
// quick to compile (no quad pairing). Made once per test process (CTest runs each case in its
// own, in parallel: each writes its own file).
struct RemovedAtExit {
  std::string path;
  ~RemovedAtExit() { std::remove(path.c_str()); }
};

const std::string& big_scene() {
  static const RemovedAtExit file = [] {
    const std::string p = tmp_path("mapped-armadillo-s2-float-" + std::to_string(getpid()) + ".qbvh16");
    const CliRun r = run_cli("compile " + cgal_mesh("armadillo.off") + " -o " + p + " --mode float --subdivide 2 -q");
    EXPECT_EQ(r.code, 0) << r.err;
    return RemovedAtExit{p};
  }();
  return file.path;
}

TEST(MappedFile, HoldsTheFileBytesAndChecksLikeALoadedScene) {
  const std::string path = big_scene();
  const MappedFile map = MappedFile::open(path);
  const std::vector<uint8_t> bytes = read_all(path);
  ASSERT_EQ(map.size(), bytes.size());
  EXPECT_EQ(reinterpret_cast<uintptr_t>(map.data()) % kSectionAlignment, 0u);
  EXPECT_EQ(std::memcmp(map.data(), bytes.data(), bytes.size()), 0);
  const FileCheck check = check_file(map.data(), map.size());
  ASSERT_TRUE(check.ok()) << check_failure_message(path, check);
  const Scene scene = Scene::load(path);
  EXPECT_EQ(check.view.node_pair_count, scene.view().node_pair_count);
  EXPECT_EQ(check.view.primitive_count, scene.view().primitive_count);
  // The view points into the map, at the offsets the CPU scene's view has in its copy.
  EXPECT_EQ(reinterpret_cast<const uint8_t*>(check.view.triangles) - map.data(),
            reinterpret_cast<const uint8_t*>(scene.view().triangles) - scene.file_bytes());
}

TEST(MappedFile, ReleasedPagesLeaveTheResidentSetAndStayReadable) {
  const std::string path = big_scene();
  const MappedFile map = MappedFile::open(path);
  const std::vector<uint8_t> bytes = read_all(path);
  const uint64_t rss_before = status_bytes("VmRSS");
  uint64_t sum = 0;
  for (uint64_t i = 0; i < map.size(); i += 4096) sum += map.data()[i];  // touch every page
  const uint64_t rss_touched = status_bytes("VmRSS");
  EXPECT_GT(rss_touched, rss_before + map.size() * 9 / 10) << "touching the map did not make it resident";
  map.release(0, map.size());
  const uint64_t rss_released = status_bytes("VmRSS");
  EXPECT_LT(rss_released, rss_before + map.size() / 10) << "release() left the pages resident";
  EXPECT_EQ(std::memcmp(map.data(), bytes.data(), bytes.size()), 0) << "released bytes read back wrong";
  EXPECT_GT(sum, 0u);
}

TEST(MappedFile, RefusesWhatIsNotARegularFileByName) {
  const std::string missing = tmp_path("mapped-missing.qbvh16");
  std::remove(missing.c_str());
  try {
    MappedFile::open(missing);
    ADD_FAILURE() << "a missing file opened";
  } catch (const LoadError& e) {
    EXPECT_NE(std::string(e.what()).find(missing), std::string::npos) << e.what();
  }
  const std::string fifo = tmp_path("mapped-fifo.qbvh16");
  std::remove(fifo.c_str());
  ASSERT_EQ(mkfifo(fifo.c_str(), 0600), 0);
  // Without O_NONBLOCK this open would wait for a writer forever.
  EXPECT_THROW(MappedFile::open(fifo), LoadError);
  std::remove(fifo.c_str());
  EXPECT_THROW(MappedFile::open(QBVH16_TEST_TMP), LoadError);  // a folder

  const std::string empty = tmp_path("mapped-empty.qbvh16");
  std::ofstream(empty).close();
  const MappedFile map = MappedFile::open(empty);
  EXPECT_EQ(map.size(), 0u);
  ASSERT_NE(map.data(), nullptr);
  EXPECT_FALSE(check_file(map.data(), map.size()).ok());
}

// Runs f in a child process under RLIMIT_DATA = what the process holds now + allowance; the
// child's exit code (3: out of memory).
template <class F>
int in_child_under_allowance(uint64_t allowance, F f) {
  const uint64_t limit = status_bytes("VmData") + allowance;
  const pid_t pid = fork();
  if (pid == 0) {
    rlimit l{};
    getrlimit(RLIMIT_DATA, &l);
    l.rlim_cur = rlim_t(limit);
    if (setrlimit(RLIMIT_DATA, &l) != 0) std::_Exit(5);
    try {
      std::_Exit(f());
    } catch (const std::bad_alloc&) {
      std::_Exit(3);
    } catch (...) {
      std::_Exit(4);
    }
  }
  int status = 0;
  waitpid(pid, &status, 0);
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

// What the GPU loader does on the host, under an allowance a fifth of the file: map, check, read
// every byte through a bounded buffer (as the upload's staging does), releasing the pages. The
// CPU runtime's copying load must fail under the same allowance, so the bound is what allows it.
TEST(MappedFile, ChecksAndStreamsAFileLargerThanItsAllowance) {
#if defined(__SANITIZE_ADDRESS__)
  // AddressSanitizer's shadow and allocator reserve their memory their own way; an RLIMIT_DATA
  // allowance means nothing there (the normal pass runs this).
  GTEST_SKIP() << "RLIMIT_DATA allowances do not apply under AddressSanitizer";
#endif
  const std::string path = big_scene();
  const std::vector<uint8_t> bytes = read_all(path);
  const uint64_t allowance = bytes.size() / 5;
  ASSERT_GT(allowance, uint64_t(8) << 20);
  uint64_t expected = 0;
  for (uint8_t b : bytes) expected = expected * 31 + b;
  const int mapped = in_child_under_allowance(allowance, [&] {
    const MappedFile map = MappedFile::open(path);
    const FileCheck check = check_file(map.data(), map.size());
    if (!check.ok()) return 1;
    map.release(0, map.size());
    std::vector<uint8_t> staging(uint64_t(4) << 20);
    uint64_t h = 0;
    for (uint64_t offset = 0; offset < map.size(); offset += staging.size()) {
      const uint64_t n = std::min<uint64_t>(staging.size(), map.size() - offset);
      std::memcpy(staging.data(), map.data() + offset, n);
      map.release(offset, n);
      for (uint64_t i = 0; i < n; ++i) h = h * 31 + staging[i];
    }
    return h == expected ? 0 : 2;
  });
  EXPECT_EQ(mapped, 0) << "map, check and stream under the allowance (3: out of memory, 2: bytes differ)";
  const int copied = in_child_under_allowance(allowance, [&] {
    const Scene scene = Scene::load(path);
    return scene.file_size() > 0 ? 0 : 1;
  });
  EXPECT_EQ(copied, 3) << "the CPU runtime's load fit in the allowance: the test would prove nothing";
}

}  // namespace
}  // namespace qbvh16::test
