// main.cpp - the few lines an app needs to embed the CPU runtime: load a file, trace a ray.
//   outside FILE.qbvh16                      prints the hit of a ray through the centre of the
//                                            scene's bounds
//   outside FILE.qbvh16 RAYS.npy HITS.bin    traces every ray with the header-only traversal
//                                            (qbvh16/detail/traverse.h), compiled with this app's
//                                            own flags, and writes the raw Hit records
// The second form is how install_test.sh checks that the numerical flags travel with the
// package: an app built with -O3 -march=native -ffp-contract=fast inlines the traversal, and its
// hits must still equal the qbvh16 program's to the bit.
#include <cstdio>
#include <cstring>
#include <fstream>
#include <limits>
#include <string>
#include <vector>

#include "qbvh16/detail/traverse.h"
#include "qbvh16/scene.h"

namespace {

int centre_ray(const qbvh16::Scene& scene) {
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
}

// The rays of a little-endian float32 .npy array of shape (N, 8), as `qbvh16 rays` writes it.
std::vector<qbvh16::Ray> read_rays(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::vector<char> bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  if (bytes.size() < 10 || std::memcmp(bytes.data(), "\x93NUMPY", 6) != 0) throw std::runtime_error(path + ": not .npy");
  const size_t header = 10 + size_t(uint8_t(bytes[8])) + 256 * size_t(uint8_t(bytes[9]));
  if (header > bytes.size() || (bytes.size() - header) % sizeof(qbvh16::Ray)) throw std::runtime_error(path + ": bad size");
  std::vector<qbvh16::Ray> rays((bytes.size() - header) / sizeof(qbvh16::Ray));
  std::memcpy(rays.data(), bytes.data() + header, rays.size() * sizeof(qbvh16::Ray));
  return rays;
}

int trace_all(const qbvh16::Scene& scene, const std::string& rays_path, const std::string& hits_path) {
  const std::vector<qbvh16::Ray> rays = read_rays(rays_path);
  std::vector<qbvh16::Hit> hits(rays.size());
  for (size_t i = 0; i < rays.size(); ++i) hits[i] = qbvh16::trace(scene.view(), rays[i], false);
  std::ofstream out(hits_path, std::ios::binary);
  out.write(reinterpret_cast<const char*>(hits.data()), std::streamsize(hits.size() * sizeof(qbvh16::Hit)));
  std::printf("%zu rays traced\n", rays.size());
  return out ? 0 : 2;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 2 && argc != 4) {
    std::fprintf(stderr, "usage: outside FILE.qbvh16 [RAYS.npy HITS.bin]\n");
    return 2;
  }
  try {
    const qbvh16::Scene scene = qbvh16::Scene::load(argv[1]);
    return argc == 2 ? centre_ray(scene) : trace_all(scene, argv[2], argv[3]);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "%s\n", e.what());
    return 2;
  }
}
