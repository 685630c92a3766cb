// pathtrace_cpu.cpp - the scene set-up, and the passes on CPU threads.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <fstream>
#include <thread>

#include "pathtrace.h"
#include "rays.h"

namespace qbvh16::pathtrace {
namespace {

struct D3 {
  double x, y, z;
};
D3 operator+(D3 a, D3 b) { return {a.x + b.x, a.y + b.y, a.z + b.z}; }
D3 operator*(double s, D3 a) { return {s * a.x, s * a.y, s * a.z}; }
D3 cross(D3 a, D3 b) { return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x}; }
double dot(D3 a, D3 b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
D3 unit(D3 a) { return (1.0 / std::sqrt(dot(a, a))) * a; }
void store(D3 a, float out[3]) {
  out[0] = float(a.x);
  out[1] = float(a.y);
  out[2] = float(a.z);
}

// A square light of side `side` whose centre lies at `distance` from `centre` in direction
// `from`, facing the centre. Computed in double on the host; the device only reads floats.
RectLight square_light(D3 centre, D3 from, double distance, double side, D3 emission) {
  const D3 normal = -1.0 * unit(from);
  D3 u = cross(normal, D3{0, 1, 0});
  if (dot(u, u) < 1e-6) u = D3{1, 0, 0};  // a light straight above: any horizontal edge will do
  u = unit(u);
  const D3 v = cross(normal, u);  // unit: normal and u are orthonormal
  const D3 middle = centre + distance * unit(from);
  RectLight l{};
  store(middle + (-0.5 * side) * u + (-0.5 * side) * v, l.corner);
  store(side * u, l.edge_u);
  store(side * v, l.edge_v);
  store((1.0 / side) * u, l.edge_u_dual);
  store((1.0 / side) * v, l.edge_v_dual);
  store(normal, l.normal);
  l.area = float(side * side);
  store(emission, l.emission);
  return l;
}

std::string cpu_name() {
  std::ifstream in("/proc/cpuinfo");
  std::string line;
  while (std::getline(in, line))
    if (line.rfind("model name", 0) == 0) {
      const size_t colon = line.find(':');
      if (colon != std::string::npos && colon + 2 <= line.size()) return line.substr(colon + 2);
    }
  return "unknown CPU";
}

}  // namespace

Params make_params(const Scene& scene, int width, int height, int max_bounces) {
  const FileHeader& h = scene.header();
  const SceneView& s = scene.view();
  // The source bounds in local space (a frame is a translation and a power-of-two scale).
  double lo[3], hi[3];
  for (int a = 0; a < 3; ++a) {
    lo[a] = s.framed ? (h.scene_min[a] - s.frame_origin[a]) * s.frame_to_local : h.scene_min[a];
    hi[a] = s.framed ? (h.scene_max[a] - s.frame_origin[a]) * s.frame_to_local : h.scene_max[a];
  }
  const D3 centre{0.5 * (lo[0] + hi[0]), 0.5 * (lo[1] + hi[1]), 0.5 * (lo[2] + hi[2])};
  const double diagonal = std::sqrt((hi[0] - lo[0]) * (hi[0] - lo[0]) + (hi[1] - lo[1]) * (hi[1] - lo[1]) +
                                    (hi[2] - lo[2]) * (hi[2] - lo[2]));
  const double radius = 0.5 * diagonal;

  Params p{};
  p.width = width;
  p.height = height;
  p.max_bounces = max_bounces;
  const tools::Camera c = tools::auto_camera(lo, hi);
  for (int a = 0; a < 3; ++a) {
    p.camera.eye[a] = c.eye[a];
    p.camera.forward[a] = c.forward[a];
    p.camera.right[a] = c.right[a];
    p.camera.up[a] = c.up[a];
  }
  p.camera.tan_half_fov_y = c.tan_half_fov_y;

  // Key light above and in front (the camera looks from +x+z), a cool fill on the left, a rim
  // light behind. At 1.8 radii from the centre with sides of 0.6 radii, every point of each
  // light lies outside the bounding sphere, hence outside the bounds: a shadow ray with
  // tmax = 1 (the light) can only be blocked by real geometry. Radiances give a mean pixel
  // value of the order of 0.2 on CGAL's meshes; their ratios, not their scale, matter.
  const double distance = 1.8 * radius, side = 0.6 * radius;
  p.lights[0] = square_light(centre, D3{0.35, 1.0, 0.45}, distance, side, D3{30.0, 27.0, 22.0});
  p.lights[1] = square_light(centre, D3{-1.0, 0.5, 0.6}, distance, side, D3{7.0, 9.0, 13.0});
  p.lights[2] = square_light(centre, D3{0.3, 0.6, -1.0}, distance, side, D3{14.0, 14.0, 14.0});
  for (int k = 0; k < 3; ++k) p.albedo[k] = 0.7f;
  p.sky[0] = 0.02f;
  p.sky[1] = 0.025f;
  p.sky[2] = 0.035f;
  // The same offset as the tool's secondary rays (tools::diffuse_rays): 1e-5 of the diagonal.
  p.epsilon = float(1e-5 * diagonal);
  return p;
}

RenderResult render_cpu(const Scene& scene, const Params& params, int passes, unsigned threads) {
  if (threads == 0) threads = std::max(1u, std::thread::hardware_concurrency());
  threads = std::min(threads, unsigned(params.height));
  RenderResult result;
  result.device = "CPU: " + cpu_name() + " (" + std::to_string(threads) + (threads == 1 ? " thread)" : " threads)");
  const size_t pixels = size_t(params.width) * size_t(params.height);
  result.sum.assign(3 * pixels, 0.0f);
  const SceneView& view = scene.view();

  // Rows are interleaved (row y to thread y % threads), a fixed split that balances the
  // costly rows through the middle of the image. Each pixel's sum is added to in pass order
  // by one thread, so the image does not depend on the split.
  auto rows = [&](unsigned first, uint32_t pass, uint64_t* rays) {
    uint64_t count = 0;
    for (int y = int(first); y < params.height; y += int(threads))
      for (int x = 0; x < params.width; ++x) {
        const Sample smp = sample_pixel(view, params, x, y, pass);
        float* px = &result.sum[3 * (size_t(y) * size_t(params.width) + size_t(x))];
        for (int c = 0; c < 3; ++c) px[c] = px[c] + smp.rgb[c];
        count += smp.rays;
      }
    *rays = count;
  };

  std::vector<uint64_t> rays(threads);
  for (int pass = 0; pass < passes; ++pass) {
    // Threads are started per pass, inside the timing: tens of microseconds against a pass of
    // hundreds of milliseconds, and no pool to explain.
    const auto t0 = std::chrono::steady_clock::now();
    std::vector<std::thread> pool;
    for (unsigned t = 1; t < threads; ++t) pool.emplace_back(rows, t, uint32_t(pass), &rays[t]);
    rows(0, uint32_t(pass), &rays[0]);
    for (std::thread& t : pool) t.join();
    const auto t1 = std::chrono::steady_clock::now();
    result.pass_ms.push_back(std::chrono::duration<double, std::milli>(t1 - t0).count());
    uint64_t total = 0;
    for (uint64_t r : rays) total += r;
    result.pass_rays.push_back(total);
  }
  return result;
}

}  // namespace qbvh16::pathtrace
