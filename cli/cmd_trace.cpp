// cmd_trace.cpp - `qbvh16 trace FILE --rays RAYS.npy --out HITS.npy` and `qbvh16 rays`.
#include <chrono>
#include <cstdio>
#include <optional>
#include <thread>

#include "commands.h"
#include "io.h"
#include "qbvh16/atomic_file.h"
#include "qbvh16/npy.h"
#include "qbvh16/scene.h"
#include "rays.h"

#if QBVH16_WITH_CUDA
#include "qbvh16/cuda/device_scene.h"
#endif

namespace qbvh16::cli {

Command add_trace(CLI::App& app, const GlobalOptions& global) {
  struct Args {
    std::string file, rays, out;
    bool any_hit = false;
    unsigned threads = 0;
    std::string device = "cpu";
  };
  auto args = std::make_shared<Args>();
  app.add_option("file", args->file, ".qbvh16 scene (- for stdin)")->required();
  app.add_option("--device", args->device, "cpu (default) or cuda (GPU 0; identical hits)")
      ->check(CLI::IsMember({"cpu", "cuda"}));
  app.add_option("--rays", args->rays, "Rays: float32 .npy of shape (N, 8): ox oy oz tmin dx dy dz tmax (- for stdin)")->required();
  app.add_option("--out", args->out, "Hits: .npy records (t f4, u f4, v f4, prim u4; and instance u4 for an instanced scene) (- for stdout)")->required();
  app.add_flag("--any-hit", args->any_hit, "Stop at the first hit found (shadow rays)");
  app.add_option("--threads", args->threads, "Worker threads (default: all cores)");
  return [args, &global] {
    if (args->file == "-" && args->rays == "-") throw std::runtime_error("the scene and the rays cannot both come from stdin");
    // On the GPU a file goes from its memory map to the device (DeviceScene::load, no host
    // copy); from stdin it is read, checked and uploaded as the CPU runtime loaded it.
    const bool cuda_from_file = args->device == "cuda" && args->file != "-";
    std::optional<Scene> scene;
    if (!cuda_from_file) scene.emplace(load_scene(args->file));
    const std::vector<Ray> rays = parse_rays_npy(read_input(args->rays), display_name(args->rays));
    // An instanced scene's hits say whose they are (InstanceHit); a one-level file's are Hit
    // records, as they always were.
    std::vector<Hit> hits;
    std::vector<InstanceHit> instance_hits;
    bool instanced = false;
    auto t0 = std::chrono::steady_clock::now();
    if (args->device == "cuda") {
#if QBVH16_WITH_CUDA
      const cuda::DeviceScene device =
          cuda_from_file ? cuda::DeviceScene::load(args->file) : cuda::DeviceScene::upload(*scene);
      instanced = device.instanced();
      t0 = std::chrono::steady_clock::now();  // the time of copies in and out and the trace
      if (instanced)
        instance_hits = device.trace_instances(rays, args->any_hit);
      else
        hits = device.trace(rays, args->any_hit);
#else
      throw std::runtime_error("this qbvh16 was built without the CUDA runtime (configure with -DQBVH16_CUDA=ON)");
#endif
    } else {
      instanced = scene->instanced();
      if (instanced) {
        instance_hits.resize(rays.size());
        scene->trace(rays.data(), instance_hits.data(), rays.size(), args->any_hit, args->threads);
      } else {
        hits.resize(rays.size());
        scene->trace(rays.data(), hits.data(), rays.size(), args->any_hit, args->threads);
      }
    }
    const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    write_file(instanced ? instance_hits_npy_bytes(instance_hits) : hits_npy_bytes(hits), args->out);
    if (!global.quiet) {
      uint64_t hit_count = 0;
      for (const Hit& h : hits) hit_count += h.prim != kInvalidId;
      for (const InstanceHit& h : instance_hits) hit_count += h.prim != kInvalidId;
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
  app.add_option("-o,--out", args->out, "Output .npy ray file (- for stdout)")->required();
  app.add_option("--kind", args->kind,
                 "camera: the render camera, WIDTH x HEIGHT rays; random: COUNT rays through the scene box; "
                 "diffuse / shadow: COUNT bounce or light rays from the camera rays' hits; "
                 "edges: COUNT rays aimed at vertices and edge midpoints")
      ->check(CLI::IsMember({"camera", "random", "diffuse", "shadow", "edges"}))
      ->capture_default_str();
  app.add_option("--width", args->width, "Camera image width (camera rays; diffuse and shadow rays start at its hits)")
      ->check(CLI::Range(1, 1 << 15))->capture_default_str();
  app.add_option("--height", args->height, "Camera image height (as --width)")
      ->check(CLI::Range(1, 1 << 15))->capture_default_str();
  app.add_option("--count", args->count, "How many rays (random, diffuse, shadow, edges)")->capture_default_str();
  app.add_option("--seed", args->seed, "Seed of the random rays (random, diffuse, shadow, edges)")->capture_default_str();
  return [args, &global] {
    const Scene scene = load_scene(args->file);
    const std::vector<Ray> rays =
        tools::ray_set(scene, args->kind, args->width, args->height, args->count, args->seed);
    write_file(rays_npy_bytes(rays), args->out);
    if (!global.quiet) std::fprintf(stderr, "%s: %zu %s rays\n", args->out.c_str(), rays.size(), args->kind.c_str());
    return 0;
  };
}

}  // namespace qbvh16::cli
