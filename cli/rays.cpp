// rays.cpp - camera and random rays. The random numbers come from SplitMix64 (splitmix64.h),
// not from <random>'s distributions, whose outputs differ between libraries.
#include "rays.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

#include "qbvh16/detail/decode.h"
#include "qbvh16/splitmix64.h"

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

double diagonal(const double lo[3], const double hi[3]) {
  double d2 = 0;
  for (int a = 0; a < 3; ++a) d2 += (hi[a] - lo[a]) * (hi[a] - lo[a]);
  return std::sqrt(d2);
}

// Hit point and unit geometric normal facing the ray's origin, of each camera ray that hit.
struct SurfacePoint {
  float p[3], n[3];
};

std::vector<SurfacePoint> camera_hits(const Scene& scene, int width, int height) {
  const FileHeader& h = scene.header();
  const std::vector<Ray> rays = camera_rays(auto_camera(h.scene_min, h.scene_max), width, height);
  std::vector<InstanceHit> hits(rays.size());
  scene.trace(rays.data(), hits.data(), rays.size(), false, 0);
  std::vector<SurfacePoint> out;
  for (size_t i = 0; i < rays.size(); ++i) {
    if (hits[i].prim == kInvalidId) continue;
    const Triangle t = normal_triangle(scene, hits[i]);
    float e1[3], e2[3];
    SurfacePoint s;
    for (int a = 0; a < 3; ++a) {
      e1[a] = t.p[1][a] - t.p[0][a];
      e2[a] = t.p[2][a] - t.p[0][a];
      s.p[a] = rays[i].org[a] + hits[i].t * rays[i].dir[a];
    }
    cross(e1, e2, s.n);
    if (!(s.n[0] * s.n[0] + s.n[1] * s.n[1] + s.n[2] * s.n[2] > 0)) continue;
    normalize(s.n);
    if (s.n[0] * rays[i].dir[0] + s.n[1] * rays[i].dir[1] + s.n[2] * rays[i].dir[2] > 0)
      for (float& c : s.n) c = -c;
    out.push_back(s);
  }
  return out;
}

}  // namespace

Triangle normal_triangle(const Scene& scene, const InstanceHit& hit) {
  if (!scene.instanced()) return scene.triangle(hit.prim);
  const auto w = scene.world_triangle(hit.instance, hit.prim);
  Triangle t;
  for (int k = 0; k < 3; ++k)
    for (int a = 0; a < 3; ++a) t.p[k][a] = float(w[k][a] - w[0][a]);
  return t;
}

Camera auto_camera(const double lo[3], const double hi[3], float fov_y_degrees) {
  Camera c{};
  float centre[3];
  double diag2 = 0;
  for (int a = 0; a < 3; ++a) {
    centre[a] = float(0.5 * (lo[a] + hi[a]));
    diag2 += (hi[a] - lo[a]) * (hi[a] - lo[a]);
  }
  // Scenes of any size (format 1.2 frames them): only a point scene needs the floor.
  const float radius = std::max(float(0.5 * std::sqrt(diag2)), std::numeric_limits<float>::denorm_min());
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

namespace {

// Secondary rays: `count` of them from the camera rays' hits, cycling over the hits; `make`
// fills one ray from a surface point, the generator and the world-space offset tmin.
template <class Make>
std::vector<Ray> from_camera_hits(const Scene& scene, int width, int height, uint64_t count, uint64_t seed,
                                  const Make& make) {
  const std::vector<SurfacePoint> points = camera_hits(scene, width, height);
  std::vector<Ray> rays;
  if (points.empty()) return rays;
  const float tmin = float(1e-5 * diagonal(scene.header().scene_min, scene.header().scene_max));
  SplitMix64 rng{seed};
  rays.resize(count);
  for (uint64_t i = 0; i < count; ++i) {
    const SurfacePoint& s = points[i % points.size()];
    Ray& ray = rays[i];
    for (int k = 0; k < 3; ++k) ray.org[k] = s.p[k];
    make(s, rng, tmin, ray);
  }
  return rays;
}

}  // namespace

std::vector<Ray> diffuse_rays(const Scene& scene, int width, int height, uint64_t count, uint64_t seed) {
  return from_camera_hits(scene, width, height, count, seed, [](const SurfacePoint& s, SplitMix64& rng, float tmin, Ray& ray) {
    // Cosine-weighted hemisphere about n, from an orthonormal frame (Duff et al. 2017).
    const float sign = s.n[2] >= 0 ? 1.0f : -1.0f;
    const float a = -1.0f / (sign + s.n[2]), b = s.n[0] * s.n[1] * a;
    const float t1[3] = {1.0f + sign * s.n[0] * s.n[0] * a, sign * b, -sign * s.n[0]};
    const float t2[3] = {b, sign + s.n[1] * s.n[1] * a, -s.n[1]};
    const double r = std::sqrt(rng.uniform()), phi = 2.0 * 3.141592653589793 * rng.uniform();
    const float x = float(r * std::cos(phi)), y = float(r * std::sin(phi)), z = float(std::sqrt(std::max(0.0, 1.0 - r * r)));
    for (int k = 0; k < 3; ++k) ray.dir[k] = x * t1[k] + y * t2[k] + z * s.n[k];
    ray.tmin = tmin;
    ray.tmax = INFINITY;
  });
}

std::vector<Ray> shadow_rays(const Scene& scene, int width, int height, uint64_t count, uint64_t seed) {
  const FileHeader& h = scene.header();
  const double diag = diagonal(h.scene_min, h.scene_max);
  return from_camera_hits(scene, width, height, count, seed, [&](const SurfacePoint& s, SplitMix64& rng, float tmin, Ray& ray) {
    // A small square light above the scene, sampled per ray: soft shadows.
    const float light[3] = {float(0.5 * (h.scene_min[0] + h.scene_max[0]) + (rng.uniform() - 0.5) * 0.2 * diag),
                            float(h.scene_max[1] + 0.75 * diag),
                            float(0.5 * (h.scene_min[2] + h.scene_max[2]) + (rng.uniform() - 0.5) * 0.2 * diag)};
    for (int k = 0; k < 3; ++k) ray.dir[k] = light[k] - s.p[k];
    const float length = std::sqrt(ray.dir[0] * ray.dir[0] + ray.dir[1] * ray.dir[1] + ray.dir[2] * ray.dir[2]);
    ray.tmin = length > 0 ? tmin / length : 0.0f;  // the same world-space offset as diffuse rays
    ray.tmax = 1.0f;
  });
}

std::vector<Ray> feature_rays(const Scene& scene, uint64_t count, uint64_t seed) {
  if (scene.instanced()) throw std::invalid_argument("edge rays are made for one-level files, not instanced scenes");
  const FileHeader& h = scene.header();
  std::vector<Ray> rays = random_rays(h.scene_min, h.scene_max, count, seed);
  SplitMix64 rng{seed ^ 0x5EEDull};
  const uint64_t ids = scene.id_count();
  for (uint64_t i = 0; i < count; ++i) {
    uint32_t id = uint32_t(rng.next() % ids);
    if (scene.is_absent(id)) --id;
    const Triangle t = scene.triangle(id);
    const uint64_t pick = rng.next() % 6;  // three vertices, three edge midpoints
    float target[3];
    for (int a = 0; a < 3; ++a)
      target[a] = pick < 3 ? t.p[pick][a] : 0.5f * t.p[pick - 3][a] + 0.5f * t.p[(pick - 2) % 3][a];
    const std::array<double, 3> world = scene.to_world(target);  // the file's local space -> world
    for (int a = 0; a < 3; ++a) rays[i].dir[a] = float(world[a] - double(rays[i].org[a]));
  }
  return rays;
}

std::vector<Ray> ray_set(const Scene& scene, const std::string& kind, int width, int height, uint64_t count,
                         uint64_t seed) {
  const FileHeader& h = scene.header();
  if (kind == "camera") return camera_rays(auto_camera(h.scene_min, h.scene_max), width, height);
  if (kind == "random") return random_rays(h.scene_min, h.scene_max, count, seed);
  if (kind == "diffuse") return diffuse_rays(scene, width, height, count, seed);
  if (kind == "shadow") return shadow_rays(scene, width, height, count, seed);
  if (kind == "edges") return feature_rays(scene, count, seed);
  throw std::invalid_argument("kind '" + kind + "' is not one of camera, random, diffuse, shadow, edges");
}

}  // namespace qbvh16::tools
