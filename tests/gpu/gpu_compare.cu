// gpu_compare.cu - traces one ray file with both runtimes, compares the hits byte for byte, and
// times the GPU. Run by tests/gpu/run_gpu_checks.sh on the GPU machine; compiled everywhere.
//
//   qbvh16_gpu_compare FILE.qbvh16 RAYS.npy [--any-hit] [--repeat N] [--label TEXT]
//   qbvh16_gpu_compare --golden DIR         (DIR: spec/vectors)
//
// Prints every differing ray (up to 20) with both hits, then one line
//   RESULT label=... rays=N differ=K gpu_mrays=... cpu_mrays=... device_bytes=... material_differ=K
// (material_differ, last so that the fields before keep their places for the scripts that read
// them: hit ids whose material, read on the GPU by hit_material, is not the CPU's).
// --golden traces each committed NAME.rays.npy of DIR on the GPU and compares the closest hits
// with the committed NAME.hits.npy (and any-hit with the CPU's), byte for byte, and every hit
// id's material read on the GPU (hit_material, decode.h, through the device view's pointers)
// with the CPU's, one line each:
//   GOLDEN NAME rays=N differ=K any_hit_differ=K material_differ=K
// An instanced scene (format 1.5) is compared on its InstanceHit records (instance included);
// its materials are not (hit ids are per instance; its objects' own vectors cover them), so
// its material_differ is 0.
// Exit status: 0 when no hit differs, 1 when some do, 2 on bad input or a CUDA error, 77 (the
// CTest skip code) for --golden without a CUDA device.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <thread>
#include <tuple>
#include <utility>
#include <vector>

#include "qbvh16/cuda/device_scene.h"
#include "qbvh16/detail/decode.h"
#include "qbvh16/npy.h"
#include "qbvh16/scene.h"

using namespace qbvh16;

namespace {

struct Args {
  std::string file, rays, label = "-";
  bool any_hit = false;
  int repeat = 10;
};

Args parse(int argc, char** argv) {
  Args a;
  std::vector<std::string> positional;
  for (int i = 1; i < argc; ++i) {
    const std::string s = argv[i];
    if (s == "--any-hit") {
      a.any_hit = true;
    } else if (s == "--repeat" && i + 1 < argc) {
      a.repeat = std::max(1, std::atoi(argv[++i]));
    } else if (s == "--label" && i + 1 < argc) {
      a.label = argv[++i];
    } else {
      positional.push_back(s);
    }
  }
  if (positional.size() != 2) throw std::invalid_argument("usage: qbvh16_gpu_compare FILE RAYS.npy [--any-hit] [--repeat N] [--label L]");
  a.file = positional[0];
  a.rays = positional[1];
  return a;
}

void print_hit(const char* who, const Hit& h) {
  std::printf("    %s t=%a u=%a v=%a prim=%u\n", who, double(h.t), double(h.u), double(h.v), h.prim);
}
void print_hit(const char* who, const InstanceHit& h) {
  std::printf("    %s t=%a u=%a v=%a prim=%u instance=%u\n", who, double(h.t), double(h.u), double(h.v), h.prim,
              h.instance);
}

// The GPU's trace into device hits of either kind: an instanced scene's hits say whose they are.
void launch(const cuda::DeviceScene& device, const Ray* rays, Hit* hits, size_t count, bool any_hit) {
  device.trace(rays, hits, count, any_hit);
}
void launch(const cuda::DeviceScene& device, const Ray* rays, InstanceHit* hits, size_t count, bool any_hit) {
  device.trace_instances(rays, hits, count, any_hit);
}

// Rays and hits (H: Hit or InstanceHit) in device memory, the hits poisoned so that a hit the
// kernel never writes shows.
template <class H = Hit>
struct DeviceRays {
  Ray* rays = nullptr;
  H* hits = nullptr;
  size_t count = 0;
  explicit DeviceRays(const std::vector<Ray>& host) : count(host.size()) {
    cuda::check(cudaMalloc(&rays, count * sizeof(Ray)), "cudaMalloc rays");
    cuda::check(cudaMalloc(&hits, count * sizeof(H)), "cudaMalloc hits");
    cuda::check(cudaMemcpy(rays, host.data(), count * sizeof(Ray), cudaMemcpyHostToDevice), "copy rays");
    cuda::check(cudaMemset(hits, 0xA5, count * sizeof(H)), "poison hits");
  }
  ~DeviceRays() {
    cudaFree(rays);
    cudaFree(hits);
  }
  DeviceRays(const DeviceRays&) = delete;
  DeviceRays& operator=(const DeviceRays&) = delete;
  std::vector<H> download() const {
    std::vector<H> out(count);
    cuda::check(cudaMemcpy(out.data(), hits, count * sizeof(H), cudaMemcpyDeviceToHost), "copy hits");
    return out;
  }
};

// Traces `rays` on the GPU into host hits (H: Hit, or InstanceHit for an instanced scene).
template <class H = Hit>
std::vector<H> gpu_trace(const cuda::DeviceScene& device, const std::vector<Ray>& rays, bool any_hit) {
  const DeviceRays<H> d(rays);
  launch(device, d.rays, d.hits, d.count, any_hit);
  cuda::check(cudaDeviceSynchronize(), "trace");
  return d.download();
}

template <class H>
uint64_t count_differ(const std::vector<H>& a, const std::vector<H>& b, const char* what) {
  uint64_t differ = 0;
  for (size_t i = 0; i < a.size(); ++i) {
    if (std::memcmp(&a[i], &b[i], sizeof(H)) == 0) continue;
    if (++differ <= 20) {
      std::printf("  ray %zu (%s):\n", i, what);
      print_hit("expected", a[i]);
      print_hit("gpu     ", b[i]);
    }
  }
  return differ;
}

__global__ void materials_kernel(SceneView scene, uint32_t ids, uint32_t* out) {
  const uint32_t id = blockIdx.x * blockDim.x + threadIdx.x;
  if (id < ids) out[id] = hit_material(scene, id);
}

// Every hit id's material on the GPU against the CPU runtime's: how many differ.
uint64_t material_differ(const Scene& scene, const cuda::DeviceScene& device) {
  const uint32_t ids = uint32_t(scene.id_count());
  uint32_t* d = nullptr;
  cuda::check(cudaMalloc(&d, ids * sizeof(uint32_t)), "cudaMalloc materials");
  materials_kernel<<<(ids + 255) / 256, 256>>>(device.view(), ids, d);
  std::vector<uint32_t> gpu(ids);
  const cudaError_t status = cudaMemcpy(gpu.data(), d, ids * sizeof(uint32_t), cudaMemcpyDeviceToHost);
  cudaFree(d);
  cuda::check(status, "materials");
  uint64_t differ = 0;
  for (uint32_t id = 0; id < ids; ++id) differ += gpu[id] != scene.material(id);
  return differ;
}

// One committed vector on the GPU, hits H (Hit, or InstanceHit for an instanced scene): its
// closest hits against the committed ones, its any-hits against the CPU's; how many differ.
template <class H>
std::pair<uint64_t, uint64_t> golden_hits(const Scene& scene, const cuda::DeviceScene& device,
                                          const std::vector<Ray>& rays, const std::vector<H>& expected) {
  const uint64_t differ = count_differ(expected, gpu_trace<H>(device, rays, false), "closest");
  std::vector<H> cpu_any(rays.size());
  scene.trace(rays.data(), cpu_any.data(), rays.size(), true, 1);
  const uint64_t any_differ = count_differ(cpu_any, gpu_trace<H>(device, rays, true), "any-hit, CPU expected");
  return {differ, any_differ};
}

// The committed vectors of spec/vectors/ on the GPU (golden_vectors_test does it on the CPU).
int golden(const std::string& dir) {
  int devices = 0;
  if (cudaGetDeviceCount(&devices) != cudaSuccess || devices == 0) {
    std::printf("qbvh16_gpu_compare: no CUDA device, golden vectors skipped\n");
    return 77;
  }
  namespace fs = std::filesystem;
  std::vector<std::string> names;
  for (const fs::directory_entry& e : fs::directory_iterator(dir))
    if (e.path().extension() == ".qbvh16") names.push_back(e.path().stem().string());
  std::sort(names.begin(), names.end());
  if (names.empty()) throw std::invalid_argument(dir + ": no .qbvh16 files");
  uint64_t failed = 0;
  for (const std::string& name : names) {
    const std::string base = (fs::path(dir) / name).string();
    const Scene scene = Scene::load(base + ".qbvh16");
    const std::vector<Ray> rays = read_rays_npy(base + ".rays.npy");
    std::ifstream in(base + ".hits.npy", std::ios::binary);
    if (!in) throw std::invalid_argument(base + ".hits.npy: cannot open");
    const std::vector<uint8_t> bytes{std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
    const cuda::DeviceScene device = cuda::DeviceScene::load(base + ".qbvh16");  // from the file's map
    uint64_t differ = 0, any_differ = 0, materials_differ = 0;
    if (scene.instanced()) {
      // InstanceHit records (instance included), through trace_instances. The materials are
      // skipped: hit ids are per instance here, and the objects' own vectors cover them.
      const std::vector<InstanceHit> expected = parse_instance_hits_npy(bytes, base + ".hits.npy");
      if (expected.size() != rays.size()) throw std::invalid_argument(base + ".hits.npy: not one hit per ray");
      std::tie(differ, any_differ) = golden_hits(scene, device, rays, expected);
    } else {
      const std::vector<Hit> expected = parse_hits_npy(bytes, base + ".hits.npy");
      if (expected.size() != rays.size()) throw std::invalid_argument(base + ".hits.npy: not one hit per ray");
      std::tie(differ, any_differ) = golden_hits(scene, device, rays, expected);
      materials_differ = material_differ(scene, device);
    }
    std::printf("GOLDEN %s rays=%zu differ=%llu any_hit_differ=%llu material_differ=%llu\n", name.c_str(),
                rays.size(), (unsigned long long)differ, (unsigned long long)any_differ,
                (unsigned long long)materials_differ);
    failed += differ + any_differ + materials_differ != 0;
  }
  std::printf("GOLDEN files=%zu failed=%llu\n", names.size(), (unsigned long long)failed);
  return failed ? 1 : 0;
}

// Both runtimes on one ray file, hits H (Hit, or InstanceHit for an instanced scene): prints
// the RESULT line; returns the exit status.
template <class H>
int compare(const Args& a, const Scene& scene, const std::vector<Ray>& rays, const cuda::DeviceScene& device) {
  // CPU reference, all cores.
  std::vector<H> cpu(rays.size());
  const auto c0 = std::chrono::steady_clock::now();
  scene.trace(rays.data(), cpu.data(), rays.size(), a.any_hit, 0);
  const double cpu_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - c0).count();

  // GPU: one warm-up, then the median of `repeat` timed launches.
  const DeviceRays<H> d(rays);
  launch(device, d.rays, d.hits, d.count, a.any_hit);
  cuda::check(cudaDeviceSynchronize(), "warm-up trace");
  const std::vector<H> gpu = d.download();
  cudaEvent_t start, stop;
  cuda::check(cudaEventCreate(&start), "event");
  cuda::check(cudaEventCreate(&stop), "event");
  std::vector<float> ms;
  for (int r = 0; r < a.repeat; ++r) {
    cuda::check(cudaEventRecord(start), "record");
    launch(device, d.rays, d.hits, d.count, a.any_hit);
    cuda::check(cudaEventRecord(stop), "record");
    cuda::check(cudaEventSynchronize(stop), "trace");
    float t = 0;
    cuda::check(cudaEventElapsedTime(&t, start, stop), "elapsed");
    ms.push_back(t);
  }
  std::sort(ms.begin(), ms.end());
  const double median_ms = ms[ms.size() / 2];

  uint64_t differ = 0, hits = 0;
  for (size_t i = 0; i < rays.size(); ++i) {
    hits += cpu[i].prim != kInvalidId;
    if (std::memcmp(&cpu[i], &gpu[i], sizeof(H)) == 0) continue;
    if (++differ <= 20) {
      const Ray& r = rays[i];
      std::printf("  ray %zu: org (%a %a %a) dir (%a %a %a) tmin %a tmax %a\n", i, double(r.org[0]), double(r.org[1]),
                  double(r.org[2]), double(r.dir[0]), double(r.dir[1]), double(r.dir[2]), double(r.tmin), double(r.tmax));
      print_hit("cpu", cpu[i]);
      print_hit("gpu", gpu[i]);
    }
  }
  // An instanced scene's objects are one-level files whose materials the golden vectors cover.
  const uint64_t materials_differ = scene.instanced() ? 0 : material_differ(scene, device);
  cudaDeviceProp prop{};
  cuda::check(cudaGetDeviceProperties(&prop, 0), "device properties");
  std::printf("RESULT label=%s gpu=\"%s\" rays=%zu hits=%llu differ=%llu gpu_ms=%.3f gpu_mrays=%.1f cpu_mrays=%.2f "
              "cpu_threads=%u device_bytes=%llu triangles=%llu bytes_per_triangle=%.2f material_differ=%llu\n",
              a.label.c_str(), prop.name, rays.size(), (unsigned long long)hits, (unsigned long long)differ, median_ms,
              rays.size() / (median_ms * 1e3), rays.size() / cpu_s * 1e-6, std::thread::hardware_concurrency(),
              (unsigned long long)device.device_bytes(), (unsigned long long)scene.header().triangle_count,
              double(device.device_bytes()) / double(scene.header().triangle_count),
              (unsigned long long)materials_differ);
  return differ + materials_differ ? 1 : 0;
}

}  // namespace

int main(int argc, char** argv) {
  try {
    if (argc == 3 && std::string(argv[1]) == "--golden") return golden(argv[2]);
    const Args a = parse(argc, argv);
    const Scene scene = Scene::load(a.file);
    const std::vector<Ray> rays = read_rays_npy(a.rays);
    const cuda::DeviceScene device = cuda::DeviceScene::load(a.file);  // from the file's map, as apps load
    return scene.instanced() ? compare<InstanceHit>(a, scene, rays, device) : compare<Hit>(a, scene, rays, device);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "qbvh16_gpu_compare: error: %s\n", e.what());
    return 2;
  }
}
