// main.cpp - the few lines an app needs to embed the CPU runtime: load a file, trace a ray.
//   outside FILE.qbvh16    prints the hit of a ray through the centre of the scene's bounds
#include <cstdio>
#include <limits>

#include "qbvh16/scene.h"

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: outside FILE.qbvh16\n");
    return 2;
  }
  try {
    const qbvh16::Scene scene = qbvh16::Scene::load(argv[1]);
    const qbvh16::FileHeader& h = scene.header();
    // From above the box's centre straight down.
    qbvh16::Ray ray{};
    ray.org[0] = float(0.5 * (h.scene_min[0] + h.scene_max[0]));
    ray.org[1] = float(h.scene_max[1] + (h.scene_max[1] - h.scene_min[1]));
    ray.org[2] = float(0.5 * (h.scene_min[2] + h.scene_max[2]));
    ray.dir[1] = -1.0f;
    ray.tmax = std::numeric_limits<float>::infinity();
    const qbvh16::Hit hit = scene.intersect(ray);
    std::printf("triangles %llu, hit t=%g prim=%u\n", (unsigned long long)h.triangle_count, hit.t, hit.prim);
    return hit.prim == qbvh16::kInvalidId ? 1 : 0;
  } catch (const qbvh16::LoadError& e) {
    std::fprintf(stderr, "%s\n", e.what());
    return 2;
  }
}
