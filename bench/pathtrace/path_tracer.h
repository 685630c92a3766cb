// path_tracer.h - one sample of a progressive path tracer, written once for the CPU and the CUDA
// runtime (QBVH16_HD), so that both render the same image to the bit.
//
// The workload of the paper's rendering benchmark: Lambertian surfaces, three rectangular area
// lights, next-event estimation with one shadow ray per surface hit, cosine-weighted bounces.
// Bit-identity rests on three rules:
//   - random numbers are a hash of (pixel, pass, depth, dimension), never a stream that
//     depends on which thread ran first;
//   - only + - * / sqrt and comparisons, each rounded as written (-ffp-contract=off on the host,
//     nvcc -fmad=false --prec-div=true --prec-sqrt=true); no sin, cos or exp, whose library
//     results differ between host and device;
//   - the traversal is qbvh16::trace_local, the very code the runtimes call.
//
// Everything lives in the file's local space (SceneView::framed): camera, lights and secondary
// ray origins. A frame is a translation and a positive power-of-two scale, so normals and
// directions are the same as in world space, and keeping hit points in local coordinates keeps
// their precision for a scene far from the origin (spec/qbvh16.md §8.8). For an unframed file
// local space is world space.
#pragma once

#include <math.h>  // sqrtf, correctly rounded on both sides (IEEE, --prec-sqrt=true)

#include <cstdint>

#include "qbvh16/detail/host_device.h"
#include "qbvh16/detail/traverse.h"

namespace qbvh16::pathtrace {

constexpr int kLightCount = 3;
constexpr float kInvPi = 0.318309886183790672f;
// Cosine sampling draws points in the unit disk by rejection (acceptance pi/4). After this many
// rejections (probability 0.215^32, about 1e-21) the sample falls back to the disk's centre,
// the normal itself, so the loop always ends.
constexpr int kDiskTries = 32;

// Random dimensions within one depth of a path.
enum Dimension : uint32_t {
  kDimLightPick = 0,
  kDimLightU = 1,
  kDimLightV = 2,
  kDimDisk = 3,           // 2 per rejection try: kDimDisk .. kDimDisk + 2 * kDiskTries - 1
  kDimPixelX = 100,       // depth 0 only: the sub-pixel position of the camera ray
  kDimPixelY = 101,
};

// A pinhole camera (the values of tools::Camera, copied so that this header needs no tool code).
struct PinholeCamera {
  float eye[3];
  float forward[3], right[3], up[3];  // orthonormal
  float tan_half_fov_y;
};

// A rectangle corner + s * edge_u + t * edge_v, s and t in [0, 1]. It emits `emission` (radiance)
// on the side `normal` points to and blocks rays on both sides. Lights are not in the BVH: rays
// intersect them analytically. `edge_u_dual` = edge_u / |edge_u|^2 (likewise v): the edges are
// orthogonal, so dot(p - corner, edge_u_dual) is s.
struct RectLight {
  float corner[3], edge_u[3], edge_v[3];
  float edge_u_dual[3], edge_v_dual[3];
  float normal[3];  // unit
  float area;
  float emission[3];
};

struct Params {
  int width, height;
  int max_bounces;  // diffuse bounce rays after the camera ray; every surface hit also sends a shadow ray
  PinholeCamera camera;
  RectLight lights[kLightCount];
  float albedo[3];  // of every surface
  float sky[3];     // radiance of a ray that leaves the scene
  float epsilon;    // tmin of rays that leave a surface, in local units along a unit direction
};

struct Sample {
  float rgb[3];
  uint32_t rays;  // traced through the BVH: camera, bounce and shadow rays
};

// --- small vector algebra, every operation in source order ----------------------------------

struct V3 {
  float x, y, z;
};

QBVH16_HD V3 v3(const float a[3]) { return V3{a[0], a[1], a[2]}; }
QBVH16_HD V3 operator+(V3 a, V3 b) { return V3{a.x + b.x, a.y + b.y, a.z + b.z}; }
QBVH16_HD V3 operator-(V3 a, V3 b) { return V3{a.x - b.x, a.y - b.y, a.z - b.z}; }
QBVH16_HD V3 operator*(float s, V3 a) { return V3{s * a.x, s * a.y, s * a.z}; }
QBVH16_HD float dot(V3 a, V3 b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
QBVH16_HD V3 cross(V3 a, V3 b) { return V3{a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x}; }

// --- counter-based random numbers -------------------------------------------------------------

// SplitMix64's finaliser (Steele, Lea and Flood 2014): a bijection that mixes every input bit.
QBVH16_HD uint64_t mix64(uint64_t z) {
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}

// A uniform float in [0, 1) that depends on its four coordinates only: 24 random bits, so the
// conversion and the scaling by 2^-24 are exact.
QBVH16_HD float random01(uint32_t pixel, uint32_t pass, uint32_t depth, uint32_t dim) {
  const uint64_t stream = mix64((uint64_t(pass) << 32 | uint64_t(depth) << 16 | uint64_t(dim)) + 0x9E3779B97F4A7C15ull);
  const uint64_t h = mix64(stream ^ (uint64_t(pixel) * 0xD1B54A32D192ED03ull));
  return float(uint32_t(h >> 40)) * 0x1.0p-24f;
}

// --- geometry ---------------------------------------------------------------------------------

// The triangle of hit id `id` as the traversal intersected it, in local space: the GPU-side
// equivalent of Scene::triangle (same decode functions, so the same bits).
QBVH16_HD void hit_triangle(const SceneView& s, uint32_t id, V3 p[3]) {
  if (!s.quantized) {
    for (int k = 0; k < 3; ++k) p[k] = v3(s.triangles[id].v[k]);
    return;
  }
  const uint32_t q = id / 2;
  const uint32_t leaf = leaf_of_primitive(s, q);  // decode.h
  const int second = (id & 1) ? 2 : 1;  // triangle 1 of a quad is (v0, v2, v3)
  float c[3][3];
  decode_quad_vertex(s, leaf, q, 0, c[0]);
  decode_quad_vertex(s, leaf, q, second, c[1]);
  decode_quad_vertex(s, leaf, q, second + 1, c[2]);
  for (int k = 0; k < 3; ++k) p[k] = v3(c[k]);
}

// The nearest light crossed by a ray in [tmin, tmax), or -1.
QBVH16_HD int intersect_lights(const Params& p, V3 org, V3 dir, float tmin, float tmax, float* t_out,
                               bool* front) {
  int found = -1;
  for (int i = 0; i < kLightCount; ++i) {
    const RectLight& l = p.lights[i];
    const V3 n = v3(l.normal);
    const float denom = dot(n, dir);
    if (denom == 0.0f) continue;
    const float t = dot(n, v3(l.corner) - org) / denom;
    if (!(t >= tmin && t < tmax)) continue;
    const V3 rel = (org + t * dir) - v3(l.corner);
    const float su = dot(rel, v3(l.edge_u_dual)), sv = dot(rel, v3(l.edge_v_dual));
    if (!(su >= 0.0f && su <= 1.0f && sv >= 0.0f && sv <= 1.0f)) continue;
    found = i;
    tmax = t;
    *t_out = t;
    *front = denom < 0.0f;
  }
  return found;
}

// A cosine-weighted direction about the unit normal n: a uniform point of the unit disk (by
// rejection: no sin or cos) lifted to the hemisphere (Malley's method), in the orthonormal
// frame of Duff et al., "Building an Orthonormal Basis, Revisited" (2017).
QBVH16_HD V3 cosine_direction(V3 n, uint32_t pixel, uint32_t pass, uint32_t depth) {
  float dx = 0.0f, dy = 0.0f;
  for (int i = 0; i < kDiskTries; ++i) {
    const float a = 2.0f * random01(pixel, pass, depth, kDimDisk + 2 * i) - 1.0f;
    const float b = 2.0f * random01(pixel, pass, depth, kDimDisk + 2 * i + 1) - 1.0f;
    if (a * a + b * b < 1.0f) {
      dx = a;
      dy = b;
      break;
    }
  }
  const float sign = n.z >= 0.0f ? 1.0f : -1.0f;
  const float c = -1.0f / (sign + n.z), d = n.x * n.y * c;
  const V3 t1{1.0f + sign * n.x * n.x * c, sign * d, -sign * n.x};
  const V3 t2{d, sign + n.y * n.y * c, -n.y};
  const float r2 = dx * dx + dy * dy;
  const float dz = sqrtf(1.0f - r2 > 0.0f ? 1.0f - r2 : 0.0f);
  return dx * t1 + dy * t2 + dz * n;
}

// --- the path -----------------------------------------------------------------------------------

// One sample of pixel (x, y) in pass `pass`: radiance along a jittered camera ray.
QBVH16_HD Sample sample_pixel(const SceneView& s, const Params& p, int x, int y, uint32_t pass) {
  Sample out{{0.0f, 0.0f, 0.0f}, 0};
  const uint32_t pixel = uint32_t(y) * uint32_t(p.width) + uint32_t(x);

  // Camera ray through a uniformly jittered point of the pixel.
  const PinholeCamera& cam = p.camera;
  const float aspect = float(p.width) / float(p.height);
  const float px = float(x) + random01(pixel, pass, 0, kDimPixelX);
  const float py = float(y) + random01(pixel, pass, 0, kDimPixelY);
  const float sx = (2.0f * px / float(p.width) - 1.0f) * cam.tan_half_fov_y * aspect;
  const float sy = (1.0f - 2.0f * py / float(p.height)) * cam.tan_half_fov_y;
  V3 dir = (v3(cam.forward) + sx * v3(cam.right)) + sy * v3(cam.up);
  dir = (1.0f / sqrtf(dot(dir, dir))) * dir;
  V3 org = v3(cam.eye);
  float tmin = 0.0f;
  float throughput[3] = {1.0f, 1.0f, 1.0f};

  for (int depth = 0;; ++depth) {
    const Ray ray{{org.x, org.y, org.z}, tmin, {dir.x, dir.y, dir.z}, kInfinity};
    const Hit hit = trace_local(s, ray, /*any_hit=*/false);
    ++out.rays;

    // A light in front of the surface ends the path. Only a camera ray adds its emission:
    // later vertices saw the lights through next-event estimation already.
    float t_light = 0.0f;
    bool front = false;
    const int light = intersect_lights(p, org, dir, tmin, hit.t, &t_light, &front);
    if (light >= 0) {
      if (depth == 0 && front)
        for (int c = 0; c < 3; ++c) out.rgb[c] = out.rgb[c] + throughput[c] * p.lights[light].emission[c];
      break;
    }
    if (hit.prim == kInvalidId) {
      for (int c = 0; c < 3; ++c) out.rgb[c] = out.rgb[c] + throughput[c] * p.sky[c];
      break;
    }

    // Geometric normal of the decoded triangle, facing the incoming ray. A triangle that
    // decoded to zero area has no normal: the path ends (it is hit only edge-on, if ever).
    V3 tri[3];
    hit_triangle(s, hit.prim, tri);
    V3 n = cross(tri[1] - tri[0], tri[2] - tri[0]);
    const float n2 = dot(n, n);
    if (!(n2 > 0.0f)) break;
    n = (1.0f / sqrtf(n2)) * n;
    if (dot(n, dir) > 0.0f) n = -1.0f * n;
    const V3 hit_point = org + hit.t * dir;

    // Next-event estimation: one point on one light, picked uniformly (pdf 1 / (3 * area)).
    const float pick = random01(pixel, pass, uint32_t(depth), kDimLightPick) * float(kLightCount);
    const int li = pick < 1.0f ? 0 : (pick < 2.0f ? 1 : 2);
    const RectLight& l = p.lights[li];
    const float su = random01(pixel, pass, uint32_t(depth), kDimLightU);
    const float sv = random01(pixel, pass, uint32_t(depth), kDimLightV);
    const V3 on_light = (v3(l.corner) + su * v3(l.edge_u)) + sv * v3(l.edge_v);
    const V3 to_light = on_light - hit_point;
    const float dist2 = dot(to_light, to_light);
    const float dist = sqrtf(dist2);
    const V3 w = (1.0f / dist) * to_light;
    const float cos_surface = dot(n, w);
    const float cos_light = -dot(v3(l.normal), w);
    if (cos_surface > 0.0f && cos_light > 0.0f) {
      // Unnormalised direction: t = 1 is the light, which lies outside the scene bounds, so
      // nothing beyond tmax = 1 could block it.
      const Ray shadow{{hit_point.x, hit_point.y, hit_point.z}, p.epsilon / dist, {to_light.x, to_light.y, to_light.z}, 1.0f};
      ++out.rays;
      if (trace_local(s, shadow, /*any_hit=*/true).prim == kInvalidId) {
        const float g = cos_surface * cos_light / dist2 * l.area * float(kLightCount) * kInvPi;
        for (int c = 0; c < 3; ++c) out.rgb[c] = out.rgb[c] + throughput[c] * p.albedo[c] * l.emission[c] * g;
      }
    }

    if (depth == p.max_bounces) break;
    // Cosine-weighted bounce: the Lambertian cosine and 1/pi cancel against the pdf.
    for (int c = 0; c < 3; ++c) throughput[c] = throughput[c] * p.albedo[c];
    org = hit_point;
    dir = cosine_direction(n, pixel, pass, uint32_t(depth));
    tmin = p.epsilon;
  }
  return out;
}

}  // namespace qbvh16::pathtrace
