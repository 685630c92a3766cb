// gpu_load_bound.cu - proves that the CUDA runtime's loader holds bounded host memory: a file
// larger than the host memory the process is allowed loads, and traces the CPU runtime's hits.
// Run by tests/gpu/run_gpu_checks.sh on the GPU machine; compiled everywhere.
//
//   qbvh16_gpu_load_bound FILE.qbvh16 RAYS.npy [--staging BYTES] [--headroom BYTES]
//
// The allowance is RLIMIT_DATA, which Linux counts over the private writable memory of a
// process (malloc, new, anonymous maps) and not over a read-only file map: it is set to what the
// process holds once CUDA is up plus the headroom (default: the staging size + 16 MiB), and the
// file must be at least twice the headroom. Under it:
//   1. control: the CPU runtime's Scene::load, which copies the file into memory, must fail
//      (in a child process, so that the limit and the failure stay there);
//   2. DeviceScene::load, with the given staging size, must succeed.
// Then, the limit lifted, the GPU's closest and any hits must equal the CPU's byte for byte.
// One line:
//   BOUND file_bytes=... headroom_bytes=... staging_bytes=... vmdata_growth=... peak_rss_bytes=...
//         cpu_load_under_limit=failed gpu_load_s=... differ=0 any_hit_differ=0
// Exit status: 0 proven, 1 not, 2 bad input or a CUDA error, 77 no CUDA device.
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <new>
#include <string>
#include <vector>

#include "qbvh16/cuda/device_scene.h"
#include "qbvh16/npy.h"
#include "qbvh16/scene.h"

using namespace qbvh16;

namespace {

// A field of /proc/self/status ("VmData", "VmHWM"), in bytes.
uint64_t proc_status_bytes(const char* field) {
  std::ifstream in("/proc/self/status");
  std::string line;
  const std::string key = std::string(field) + ":";
  while (std::getline(in, line))
    if (line.compare(0, key.size(), key) == 0) return std::strtoull(line.c_str() + key.size(), nullptr, 10) * 1024;
  throw std::runtime_error(std::string("/proc/self/status has no ") + field);
}

void set_data_limit(rlim_t bytes) {
  rlimit l{};
  getrlimit(RLIMIT_DATA, &l);
  l.rlim_cur = bytes;
  if (setrlimit(RLIMIT_DATA, &l) != 0) throw std::runtime_error(std::string("setrlimit: ") + std::strerror(errno));
}

// The CPU runtime's load under the limit, in a child: true if it failed, as it must.
bool cpu_load_fails_under(rlim_t limit, const std::string& path) {
  const pid_t pid = fork();
  if (pid == 0) {
    int code = 0;  // loaded: the control did not bind
    try {
      set_data_limit(limit);
      const Scene scene = Scene::load(path);
      std::fprintf(stderr, "control: Scene::load loaded %llu bytes under the limit\n",
                   (unsigned long long)scene.file_size());
    } catch (const std::bad_alloc&) {
      code = 3;
    } catch (const std::exception& e) {
      std::fprintf(stderr, "control: Scene::load failed otherwise: %s\n", e.what());
      code = 4;
    }
    std::_Exit(code);  // no destructors: the CUDA state belongs to the parent
  }
  int status = 0;
  if (pid < 0 || waitpid(pid, &status, 0) != pid) throw std::runtime_error("fork/waitpid failed");
  return WIFEXITED(status) && WEXITSTATUS(status) == 3;
}

int differing(const std::vector<Hit>& a, const std::vector<Hit>& b) {
  int n = 0;
  for (size_t i = 0; i < a.size(); ++i) n += std::memcmp(&a[i], &b[i], sizeof(Hit)) != 0;
  return n;
}

int run(int argc, char** argv) {
  std::vector<std::string> positional;
  uint64_t staging = uint64_t(8) << 20, headroom = 0;
  for (int i = 1; i < argc; ++i) {
    const std::string s = argv[i];
    if (s == "--staging" && i + 1 < argc) staging = std::strtoull(argv[++i], nullptr, 10);
    else if (s == "--headroom" && i + 1 < argc) headroom = std::strtoull(argv[++i], nullptr, 10);
    else positional.push_back(s);
  }
  if (positional.size() != 2) {
    std::fprintf(stderr, "usage: qbvh16_gpu_load_bound FILE.qbvh16 RAYS.npy [--staging BYTES] [--headroom BYTES]\n");
    return 2;
  }
  const std::string path = positional[0];
  if (headroom == 0) headroom = staging + (uint64_t(16) << 20);
  int devices = 0;
  if (cudaGetDeviceCount(&devices) != cudaSuccess || devices == 0) {
    std::fprintf(stderr, "qbvh16_gpu_load_bound: no CUDA device\n");
    return 77;
  }
  const std::vector<Ray> rays = read_rays_npy(positional[1]);  // before the limit
  cuda::check(cudaFree(nullptr), "cudaFree (CUDA initialization)");
  const uint64_t file_bytes = std::ifstream(path, std::ios::binary | std::ios::ate).tellg();
  if (file_bytes < 2 * headroom) {
    std::fprintf(stderr, "%s: %llu bytes is less than twice the headroom (%llu): it would prove nothing\n",
                 path.c_str(), (unsigned long long)file_bytes, (unsigned long long)headroom);
    return 2;
  }
  const uint64_t before = proc_status_bytes("VmData");
  const rlim_t limit = rlim_t(before + headroom);
  const bool control = cpu_load_fails_under(limit, path);

  set_data_limit(limit);
  cuda::DeviceLoadOptions options;
  options.staging_bytes = staging;
  const auto t0 = std::chrono::steady_clock::now();
  bool loaded = false;
  cuda::DeviceScene device = [&] {
    try {
      cuda::DeviceScene d = cuda::DeviceScene::load(path, options);
      loaded = true;
      return d;
    } catch (const std::bad_alloc&) {
      set_data_limit(RLIM_INFINITY);
      std::fprintf(stderr, "DeviceScene::load ran out of its allowance\n");
      std::exit(1);
    }
  }();
  const double load_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  const uint64_t after = proc_status_bytes("VmData");
  set_data_limit(RLIM_INFINITY);

  const Scene scene = Scene::load(path);
  std::vector<Hit> cpu(rays.size()), cpu_any(rays.size());
  scene.trace(rays.data(), cpu.data(), rays.size(), false, 0);
  scene.trace(rays.data(), cpu_any.data(), rays.size(), true, 0);
  const int differ = differing(cpu, device.trace(rays, false));
  const int any_differ = differing(cpu_any, device.trace(rays, true));
  std::printf("BOUND file_bytes=%llu headroom_bytes=%llu staging_bytes=%llu vmdata_growth=%lld peak_rss_bytes=%llu "
              "cpu_load_under_limit=%s gpu_load=%s gpu_load_s=%.3f rays=%zu differ=%d any_hit_differ=%d\n",
              (unsigned long long)file_bytes, (unsigned long long)headroom,
              (unsigned long long)device.staging_bytes(), (long long)after - (long long)before,
              (unsigned long long)proc_status_bytes("VmHWM"), control ? "failed" : "LOADED", loaded ? "ok" : "failed",
              load_s, rays.size(), differ, any_differ);
  return control && loaded && differ == 0 && any_differ == 0 ? 0 : 1;
}

}  // namespace

int main(int argc, char** argv) {
  try {
    return run(argc, argv);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "qbvh16_gpu_load_bound: %s\n", e.what());
    return 2;
  }
}
