// device_compare.cu - the CPU/GPU bit-identity check of the path tracer, for a GPU machine
// without the tools' packages (built by device_compare.sh with nvcc alone, no OpenEXR, CLI11
// or compiler): renders FILE on the CUDA device and on CPU threads, compares the per-pixel
// sums bit for bit and prints both devices' times.
//
//   qbvh16_pathtrace_compare FILE.qbvh16 [WIDTH HEIGHT PASSES CPU_THREADS]
#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <cstring>

#include "pathtrace.h"

namespace {

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v.size() % 2 ? v[v.size() / 2] : 0.5 * (v[v.size() / 2 - 1] + v[v.size() / 2]);
}

void report(const char* file, const qbvh16::pathtrace::RenderResult& r, int passes) {
  uint64_t rays = 0;
  for (uint64_t n : r.pass_rays) rays += n;
  const double ms = median(r.pass_ms), per_pass = double(rays) / passes;
  std::printf("RESULT %s | %s | %.3f ms/pass (median of %d) | %.0f rays/pass | %.1f Mrays/s\n", file, r.device.c_str(),
              ms, passes, per_pass, per_pass / (ms * 1e3));
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 2 && argc != 6) {
    std::fprintf(stderr, "usage: qbvh16_pathtrace_compare FILE.qbvh16 [WIDTH HEIGHT PASSES CPU_THREADS]\n");
    return 2;
  }
  const int width = argc == 6 ? std::atoi(argv[2]) : 1024, height = argc == 6 ? std::atoi(argv[3]) : 768;
  const int passes = argc == 6 ? std::atoi(argv[4]) : 16;
  const unsigned threads = argc == 6 ? unsigned(std::atoi(argv[5])) : 0;
  try {
    const qbvh16::Scene scene = qbvh16::Scene::load(argv[1]);
    const qbvh16::pathtrace::Params params = qbvh16::pathtrace::make_params(scene, width, height, 3);
    const auto gpu = qbvh16::pathtrace::render_cuda(scene, params, passes);
    const auto cpu = qbvh16::pathtrace::render_cpu(scene, params, passes, threads);
    report(argv[1], gpu, passes);
    report(argv[1], cpu, passes);
    size_t differ = 0;
    for (size_t i = 0; i < cpu.sum.size(); ++i)
      if (std::memcmp(&cpu.sum[i], &gpu.sum[i], sizeof(float)) != 0) {
        if (differ < 5)
          std::printf("  pixel %zu channel %zu: cpu %.9g gpu %.9g\n", i / 3, i % 3, cpu.sum[i], gpu.sum[i]);
        ++differ;
      }
    const bool same_rays = cpu.pass_rays == gpu.pass_rays;
    std::printf("COMPARE %s: %zu of %zu values differ, ray counts %s\n", argv[1], differ, cpu.sum.size(),
                same_rays ? "equal" : "DIFFER");
    return differ == 0 && same_rays ? 0 : 1;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "qbvh16_pathtrace_compare: error: %s\n", e.what());
    return 2;
  }
}
