// rays.cpp - camera and random rays. The random numbers come from SplitMix64 mapped to
// floats by hand, not from <random>'s distributions, whose outputs differ between libraries.
#include "rays.h"

#include <algorithm>
#include <cmath>

namespace qbvh16::tools {
namespace {

void normalize(float v[3]) {
  const float len = std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
  for (int a = 0; a < 3; ++a) v[a] /= len;
}

void cross(const float a[3], const float b[3], float out[3]) {
  out[0] = a[1] * b[2] - a[2] * b[1];
  out[1] = a[2] * b[0] - a[0] * b[2];
  out[2] = a[0] * b[1] - a[1] * b[0];
}

struct SplitMix64 {
  uint64_t state;
  uint64_t next() {
    uint64_t z = (state += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
  }
  double uniform() { return double(next() >> 11) * 0x1.0p-53; }  // [0, 1)
};

}  // namespace

Camera auto_camera(const double lo[3], const double hi[3], float fov_y_degrees) {
  Camera c{};
  float centre[3];
  double diag2 = 0;
  for (int a = 0; a < 3; ++a) {
    centre[a] = float(0.5 * (lo[a] + hi[a]));
    diag2 += (hi[a] - lo[a]) * (hi[a] - lo[a]);
  }
  const float radius = std::max(float(0.5 * std::sqrt(diag2)), 1e-30f);
  c.tan_half_fov_y = std::tan(fov_y_degrees * 3.14159265f / 360.0f);
  const float distance = radius / std::sin(fov_y_degrees * 3.14159265f / 360.0f);
  float dir[3] = {0.55f, 0.45f, 0.70f};
  normalize(dir);
  for (int a = 0; a < 3; ++a) {
    c.eye[a] = centre[a] + dir[a] * distance;
    c.forward[a] = -dir[a];
  }
  const float world_up[3] = {0, 1, 0};
  cross(c.forward, world_up, c.right);
  normalize(c.right);
  cross(c.right, c.forward, c.up);
  return c;
}

std::vector<Ray> camera_rays(const Camera& c, int width, int height) {
  std::vector<Ray> rays(size_t(width) * size_t(height));
  const float aspect = float(width) / float(height);
  for (int y = 0; y < height; ++y)
    for (int x = 0; x < width; ++x) {
      const float sx = (2.0f * (float(x) + 0.5f) / float(width) - 1.0f) * c.tan_half_fov_y * aspect;
      const float sy = (1.0f - 2.0f * (float(y) + 0.5f) / float(height)) * c.tan_half_fov_y;
      Ray& r = rays[size_t(y) * size_t(width) + size_t(x)];
      float d[3];
      for (int a = 0; a < 3; ++a) d[a] = c.forward[a] + sx * c.right[a] + sy * c.up[a];
      normalize(d);
      for (int a = 0; a < 3; ++a) {
        r.org[a] = c.eye[a];
        r.dir[a] = d[a];
      }
      r.tmin = 0.0f;
      r.tmax = INFINITY;
    }
  return rays;
}

std::vector<Ray> random_rays(const double lo[3], const double hi[3], uint64_t count, uint64_t seed) {
  SplitMix64 rng{seed};
  double diag2 = 0;
  for (int a = 0; a < 3; ++a) diag2 += (hi[a] - lo[a]) * (hi[a] - lo[a]);
  const double margin = 0.25 * std::sqrt(diag2);
  std::vector<Ray> rays(count);
  for (Ray& r : rays) {
    for (int a = 0; a < 3; ++a) r.org[a] = float(lo[a] - margin + rng.uniform() * (hi[a] - lo[a] + 2 * margin));
    const double z = 2.0 * rng.uniform() - 1.0;
    const double phi = 2.0 * 3.141592653589793 * rng.uniform();
    const double s = std::sqrt(std::max(0.0, 1.0 - z * z));
    r.dir[0] = float(s * std::cos(phi));
    r.dir[1] = float(s * std::sin(phi));
    r.dir[2] = float(z);
    r.tmin = 0.0f;
    r.tmax = INFINITY;
  }
  return rays;
}

}  // namespace qbvh16::tools
