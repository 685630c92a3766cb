// render_cpu - an app that embeds the CPU runtime: load a .qbvh16 file, shoot one camera ray
// per pixel, shade by the hit triangle's normal, write a binary PPM. Only the runtime and the
// standard library are used.
//
//   example_render_cpu SCENE.qbvh16 OUT.ppm [WIDTH HEIGHT]
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <vector>

#include "qbvh16/scene.h"

int main(int argc, char** argv) {
  if (argc != 3 && argc != 5) {
    std::fprintf(stderr, "usage: example_render_cpu SCENE.qbvh16 OUT.ppm [WIDTH HEIGHT]\n");
    return 2;
  }
  const int width = argc == 5 ? std::atoi(argv[3]) : 640, height = argc == 5 ? std::atoi(argv[4]) : 480;
  try {
    const qbvh16::Scene scene = qbvh16::Scene::load(argv[1]);
    const qbvh16::FileHeader& h = scene.header();
    // A camera on the +z side of the bounds, looking at their centre.
    float centre[3], radius = 0;
    for (int a = 0; a < 3; ++a) {
      centre[a] = float(0.5 * (h.scene_min[a] + h.scene_max[a]));
      radius = std::fmax(radius, float(0.5 * (h.scene_max[a] - h.scene_min[a])));
    }
    const float eye[3] = {centre[0], centre[1], centre[2] + 3.0f * radius};
    std::vector<qbvh16::Ray> rays(size_t(width) * height);
    for (int y = 0; y < height; ++y)
      for (int x = 0; x < width; ++x) {
        qbvh16::Ray& r = rays[size_t(y) * width + x];
        const float sx = (2.0f * (x + 0.5f) / width - 1.0f) * 0.4f * width / height;
        const float sy = (1.0f - 2.0f * (y + 0.5f) / height) * 0.4f;
        const float d[3] = {sx, sy, -1.0f};
        const float len = std::sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
        for (int a = 0; a < 3; ++a) {
          r.org[a] = eye[a];
          r.dir[a] = d[a] / len;
        }
        r.tmin = 0.0f;
        r.tmax = INFINITY;
      }
    std::vector<qbvh16::Hit> hits(rays.size());
    scene.trace(rays.data(), hits.data(), rays.size(), /*any_hit=*/false, /*threads=*/0);

    std::ofstream out(argv[2], std::ios::binary);
    out << "P6\n" << width << " " << height << "\n255\n";
    for (size_t i = 0; i < hits.size(); ++i) {
      unsigned char rgb[3] = {20, 20, 24};
      if (hits[i].prim != qbvh16::kInvalidId) {
        const qbvh16::Triangle t = scene.triangle(hits[i].prim);
        float e1[3], e2[3];
        for (int a = 0; a < 3; ++a) {
          e1[a] = t.p[1][a] - t.p[0][a];
          e2[a] = t.p[2][a] - t.p[0][a];
        }
        const float n[3] = {e1[1] * e2[2] - e1[2] * e2[1], e1[2] * e2[0] - e1[0] * e2[2], e1[0] * e2[1] - e1[1] * e2[0]};
        const float len = std::sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
        for (int a = 0; a < 3; ++a) rgb[a] = (unsigned char)(len > 0 ? 127.5f + 127.0f * n[a] / len : 0);
      }
      out.write(reinterpret_cast<const char*>(rgb), 3);
    }
    if (!out) {
      std::fprintf(stderr, "%s: write failed\n", argv[2]);
      return 2;
    }
  } catch (const qbvh16::LoadError& e) {
    std::fprintf(stderr, "%s\n", e.what());
    return 2;
  }
  return 0;
}
