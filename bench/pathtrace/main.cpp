// main.cpp - `qbvh16_pathtrace FILE.qbvh16`: the paper's rendering workload as a benchmark.
//
// Progressive path tracing, one sample per pixel per pass, each pass timed on its own; prints
// the median time per pass, the rays traced per pass and the ray rate. The image statistics
// (mean, and a hash of the averaged float image) let runs on different devices or thread
// counts be compared to the bit without writing images.
#include <CLI/CLI.hpp>
#include <algorithm>
#include <cinttypes>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <nlohmann/json.hpp>

#include "image.h"
#include "pathtrace.h"

namespace {

using namespace qbvh16;

const char* mode_name(const FileHeader& h) {
  return (h.feature_flags & kFeatureWatertight) ? "watertight" : (h.feature_flags & kFeatureQuantized) ? "paper" : "float";
}

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  const size_t n = v.size();
  return n == 0 ? 0.0 : (n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]));
}

// FNV-1a over the bytes of the floats: equal hashes mean equal images, to the bit.
uint64_t fnv1a(const std::vector<float>& values) {
  uint64_t h = 0xCBF29CE484222325ull;
  for (float f : values) {
    uint32_t bits;
    std::memcpy(&bits, &f, sizeof bits);
    for (int b = 0; b < 4; ++b) h = (h ^ ((bits >> (8 * b)) & 0xFFu)) * 0x100000001B3ull;
  }
  return h;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"qbvh16_pathtrace: progressive path tracing benchmark (3 area lights, Lambertian, NEE)"};
  std::string file, out, device = "cpu";
  int width = 1024, height = 768, passes = 16, bounces = 3;
  unsigned threads = 0;
  bool json = false;
  app.add_option("file", file, ".qbvh16 scene")->required();
  app.add_option("--width", width, "Width in pixels")->check(CLI::Range(1, 1 << 15))->capture_default_str();
  app.add_option("--height", height, "Height in pixels")->check(CLI::Range(1, 1 << 15))->capture_default_str();
  app.add_option("--passes", passes, "Passes of one sample per pixel")->check(CLI::Range(1, 1 << 16))->capture_default_str();
  app.add_option("--bounces", bounces, "Diffuse bounces after the camera ray")->check(CLI::Range(0, 64))->capture_default_str();
  app.add_option("--threads", threads, "CPU threads (default: all cores)");
  app.add_option("--device", device, "cpu or cuda")->check(CLI::IsMember({"cpu", "cuda"}))->capture_default_str();
  app.add_option("--out", out, "Write the averaged image (.exr linear, or .png)");
  app.add_flag("--json", json, "One JSON object on stdout");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int code = app.exit(e);
    return code == 0 ? 0 : 2;
  }

  try {
    const Scene scene = Scene::load(file);
    const pathtrace::Params params = pathtrace::make_params(scene, width, height, bounces);
    pathtrace::RenderResult r;
    if (device == "cuda") {
#if defined(QBVH16_PATHTRACE_CUDA)
      r = pathtrace::render_cuda(scene, params, passes);
#else
      std::fprintf(stderr, "qbvh16_pathtrace: error: built without CUDA (QBVH16_CUDA=OFF or no nvcc)\n");
      return 2;
#endif
    } else {
      r = pathtrace::render_cpu(scene, params, passes, threads);
    }

    std::vector<float> image(r.sum.size());
    for (size_t i = 0; i < image.size(); ++i) image[i] = r.sum[i] / float(passes);
    double mean = 0.0;
    for (float v : image) mean += v;
    mean /= double(image.size());
    uint64_t rays_total = 0;
    for (uint64_t n : r.pass_rays) rays_total += n;
    const double rays_per_pass = double(rays_total) / double(passes);
    const double ms = median(r.pass_ms);
    // The rate of a typical pass: mean rays of a pass over the median pass time.
    const double mrays = ms > 0 ? rays_per_pass / (ms * 1e-3) * 1e-6 : 0.0;
    char hash[17];
    std::snprintf(hash, sizeof hash, "%016" PRIx64, fnv1a(image));
    if (!out.empty()) tools::write_image(out, width, height, image);

    if (json) {
      nlohmann::json j;
      j["file"] = file;
      j["mode"] = mode_name(scene.header());
      j["triangles"] = scene.header().triangle_count;
      j["device"] = r.device;
      j["width"] = width;
      j["height"] = height;
      j["passes"] = passes;
      j["bounces"] = bounces;
      j["ms_per_pass"] = ms;  // the median pass
      j["pass_ms"] = r.pass_ms;
      j["rays_per_pass"] = rays_per_pass;
      j["rays_total"] = rays_total;
      j["mrays"] = mrays;  // Mrays/s
      j["image_mean"] = mean;
      j["image_hash"] = hash;
      std::printf("%s\n", j.dump().c_str());
    } else {
      std::printf("%s: %s mode, %" PRIu64 " triangles, %dx%d, %d bounces\n", file.c_str(), mode_name(scene.header()),
                  scene.header().triangle_count, width, height, bounces);
      std::printf("device          %s\n", r.device.c_str());
      std::printf("passes          %d\n", passes);
      std::printf("ms per pass     %.2f (median)\n", ms);
      std::printf("rays per pass   %.0f (camera + bounce + shadow)\n", rays_per_pass);
      std::printf("Mrays/s         %.2f\n", mrays);
      std::printf("image           mean %.6f, hash %s\n", mean, hash);
    }
    if (!std::isfinite(mean)) {
      std::fprintf(stderr, "qbvh16_pathtrace: error: the image mean is not finite\n");
      return 1;
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "qbvh16_pathtrace: error: %s\n", e.what());
    return 2;
  }
  return 0;
}
