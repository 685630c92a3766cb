// cmd_render.cpp - `qbvh16 render FILE -o OUT.png|OUT.exr`: a headlight-shaded view.
#include <chrono>
#include <cmath>
#include <cstdio>

#include "commands.h"
#include "io.h"
#include "image.h"
#include "qbvh16/scene.h"
#include "rays.h"

namespace qbvh16::cli {

Command add_render(CLI::App& app, const GlobalOptions& global) {
  struct Args {
    std::string file, out;
    int width = 1024, height = 768;
    unsigned threads = 0;
  };
  auto args = std::make_shared<Args>();
  app.add_option("file", args->file, ".qbvh16 scene (- for stdin)")->required();
  app.add_option("-o,--output", args->out, "Image: .png (sRGB) or .exr (linear)")->required();
  app.add_option("--width", args->width, "Width in pixels")->check(CLI::Range(1, 1 << 15))->capture_default_str();
  app.add_option("--height", args->height, "Height in pixels")->check(CLI::Range(1, 1 << 15))->capture_default_str();
  app.add_option("--threads", args->threads, "Worker threads (default: all cores)");
  return [args, &global] {
    const Scene scene = load_scene(args->file);
    const FileHeader& h = scene.header();
    const std::vector<Ray> rays = tools::camera_rays(tools::auto_camera(h.scene_min, h.scene_max), args->width, args->height);
    std::vector<InstanceHit> hits(rays.size());
    const auto t0 = std::chrono::steady_clock::now();
    scene.trace(rays.data(), hits.data(), rays.size(), false, args->threads);
    const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    std::vector<float> rgb(3 * rays.size());
    for (size_t i = 0; i < rays.size(); ++i) {
      float* c = &rgb[3 * i];
      if (hits[i].prim == kInvalidId) {
        const float y = float(i / size_t(args->width)) / float(args->height);
        c[0] = c[1] = c[2] = 0.02f + 0.06f * y;
        continue;
      }
      // Headlight shading of the geometric normal: the decoded triangle, as it was hit.
      const Triangle t = tools::normal_triangle(scene, hits[i]);
      float e1[3], e2[3], n[3];
      for (int a = 0; a < 3; ++a) {
        e1[a] = t.p[1][a] - t.p[0][a];
        e2[a] = t.p[2][a] - t.p[0][a];
      }
      n[0] = e1[1] * e2[2] - e1[2] * e2[1];
      n[1] = e1[2] * e2[0] - e1[0] * e2[2];
      n[2] = e1[0] * e2[1] - e1[1] * e2[0];
      const float len = std::sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
      const Ray& r = rays[i];
      const float cosine = len > 0 ? std::fabs(n[0] * r.dir[0] + n[1] * r.dir[1] + n[2] * r.dir[2]) / len : 0.0f;
      const float shade = 0.08f + 0.92f * cosine;
      c[0] = 0.80f * shade;
      c[1] = 0.74f * shade;
      c[2] = 0.66f * shade;
    }
    tools::write_image(args->out, args->width, args->height, rgb);
    if (!global.quiet)
      std::fprintf(stderr, "%s: %dx%d, %.3f s tracing (%.2f Mrays/s)\n", args->out.c_str(), args->width, args->height,
                   seconds, seconds > 0 ? rays.size() / seconds * 1e-6 : 0.0);
    return 0;
  };
}

}  // namespace qbvh16::cli
