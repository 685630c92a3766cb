// cmd_trace.cpp - `qbvh16 trace FILE --rays RAYS.npy --out HITS.npy` and `qbvh16 rays`.
#include <chrono>
#include <cstdio>
#include <thread>

#include "commands.h"
#include "npy.h"
#include "qbvh16/scene.h"
#include "rays.h"
#include "writer.h"

namespace qbvh16::cli {

Command add_trace(CLI::App& app, const GlobalOptions& global) {
  struct Args {
    std::string file, rays, out;
    bool any_hit = false;
    unsigned threads = 0;
  };
  auto args = std::make_shared<Args>();
  app.add_option("file", args->file, ".qbvh16 scene")->required();
  app.add_option("--rays", args->rays, "Rays: float32 .npy of shape (N, 8): ox oy oz tmin dx dy dz tmax")->required();
  app.add_option("--out", args->out, "Hits: .npy records (t f4, u f4, v f4, prim u4)")->required();
  app.add_flag("--any-hit", args->any_hit, "Stop at the first hit found (shadow rays)");
  app.add_option("--threads", args->threads, "Worker threads (default: all cores)");
  return [args, &global] {
    const Scene scene = Scene::load(args->file);
    const std::vector<Ray> rays = tools::read_rays_npy(args->rays);
    std::vector<Hit> hits(rays.size());
    const auto t0 = std::chrono::steady_clock::now();
    scene.trace(rays.data(), hits.data(), rays.size(), args->any_hit, args->threads);
    const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    compiler::write_file(tools::hits_npy_bytes(hits), args->out);
    if (!global.quiet) {
      uint64_t hit_count = 0;
      for (const Hit& h : hits) hit_count += h.prim != kInvalidId;
      std::fprintf(stderr, "%s: %zu rays, %llu hits, %.3f s, %.2f Mrays/s\n", args->out.c_str(), rays.size(),
                   (unsigned long long)hit_count, seconds, seconds > 0 ? rays.size() / seconds * 1e-6 : 0.0);
    }
    return 0;
  };
}

Command add_rays(CLI::App& app, const GlobalOptions& global) {
  struct Args {
    std::string file, out, kind = "camera";
    int width = 1024, height = 768;
    uint64_t count = 1000000, seed = 1;
  };
  auto args = std::make_shared<Args>();
  app.add_option("file", args->file, ".qbvh16 scene (its bounds place the rays)")->required();
  app.add_option("-o,--out", args->out, "Output .npy ray file")->required();
  app.add_option("--kind", args->kind, "camera (the render camera, WIDTH x HEIGHT rays) or random")
      ->check(CLI::IsMember({"camera", "random"}));
  app.add_option("--width", args->width, "Camera rays: image width")->check(CLI::Range(1, 1 << 15));
  app.add_option("--height", args->height, "Camera rays: image height")->check(CLI::Range(1, 1 << 15));
  app.add_option("--count", args->count, "Random rays: how many");
  app.add_option("--seed", args->seed, "Random rays: seed");
  return [args, &global] {
    const Scene scene = Scene::load(args->file);
    const FileHeader& h = scene.header();
    const std::vector<Ray> rays =
        args->kind == "camera" ? tools::camera_rays(tools::auto_camera(h.scene_min, h.scene_max), args->width, args->height)
                               : tools::random_rays(h.scene_min, h.scene_max, args->count, args->seed);
    compiler::write_file(tools::rays_npy_bytes(rays), args->out);
    if (!global.quiet) std::fprintf(stderr, "%s: %zu %s rays\n", args->out.c_str(), rays.size(), args->kind.c_str());
    return 0;
  };
}

}  // namespace qbvh16::cli
