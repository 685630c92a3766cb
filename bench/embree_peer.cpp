// embree_peer.cpp - building and tracing with Embree 3 for the side-by-side figures.
#include "embree_peer.h"

#include <embree3/rtcore.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <thread>

namespace qbvh16::bench {
namespace {

// Embree calls this from its build threads for every block it allocates (bytes > 0) or frees.
bool count_bytes(void* user, ssize_t bytes, bool /*post*/) {
  static_cast<std::atomic<int64_t>*>(user)->fetch_add(int64_t(bytes));
  return true;
}

void fail_on_error(RTCDevice device, const char* what) {
  const RTCError e = rtcGetDeviceError(device);
  if (e != RTC_ERROR_NONE) throw std::runtime_error(std::string("Embree: ") + what + " failed (error " + std::to_string(int(e)) + ")");
}

// Runs body(first, end) over [0, count) in chunks on `threads` threads.
template <class Body>
void parallel_chunks(uint64_t count, unsigned threads, Body body) {
  constexpr uint64_t kChunk = 4096;  // a multiple of 8, so packets never straddle chunks
  std::atomic<uint64_t> next{0};
  auto worker = [&] {
    for (;;) {
      const uint64_t first = next.fetch_add(kChunk);
      if (first >= count) return;
      body(first, std::min(count, first + kChunk));
    }
  };
  std::vector<std::thread> pool;
  for (unsigned t = 1; t < threads; ++t) pool.emplace_back(worker);
  worker();
  for (std::thread& t : pool) t.join();
}

}  // namespace

const char* embree_config_name(EmbreeConfig c) { return c == EmbreeConfig::High ? "high" : "compact"; }

struct EmbreeScene::Impl {
  RTCDevice device = nullptr;
  RTCScene scene = nullptr;
  std::atomic<int64_t> bytes{0};
};

EmbreeScene::EmbreeScene(const compiler::SourceMesh& mesh, EmbreeConfig config, unsigned build_threads)
    : impl_(std::make_unique<Impl>()) {
  const std::string options = "threads=" + std::to_string(build_threads);
  impl_->device = rtcNewDevice(options.c_str());
  if (!impl_->device) throw std::runtime_error("Embree: rtcNewDevice failed");
  rtcSetDeviceMemoryMonitorFunction(impl_->device, count_bytes, &impl_->bytes);
  impl_->scene = rtcNewScene(impl_->device);
  const RTCBuildQuality quality = config == EmbreeConfig::High ? RTC_BUILD_QUALITY_HIGH : RTC_BUILD_QUALITY_MEDIUM;
  rtcSetSceneFlags(impl_->scene, config == EmbreeConfig::Compact ? RTC_SCENE_FLAG_COMPACT : RTC_SCENE_FLAG_NONE);
  rtcSetSceneBuildQuality(impl_->scene, quality);

  RTCGeometry g = rtcNewGeometry(impl_->device, RTC_GEOMETRY_TYPE_TRIANGLE);
  const size_t nv = mesh.positions.size(), nt = mesh.triangles.size();
  auto* v = static_cast<float*>(
      rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3, 3 * sizeof(float), nv));
  auto* idx = static_cast<uint32_t*>(
      rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3, 3 * sizeof(uint32_t), nt));
  fail_on_error(impl_->device, "allocating the buffers");
  for (size_t i = 0; i < nv; ++i)
    for (int a = 0; a < 3; ++a) v[3 * i + a] = float(mesh.positions[i][a]);
  for (size_t i = 0; i < nt; ++i)
    for (int k = 0; k < 3; ++k) idx[3 * i + k] = mesh.triangles[i][k];
  rtcSetGeometryBuildQuality(g, quality);
  rtcCommitGeometry(g);
  rtcAttachGeometry(impl_->scene, g);
  rtcReleaseGeometry(g);
  build_.buffer_bytes = uint64_t(std::max<int64_t>(0, impl_->bytes.load()));

  const auto t0 = std::chrono::steady_clock::now();
  rtcCommitScene(impl_->scene);
  build_.build_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  fail_on_error(impl_->device, "rtcCommitScene");
  build_.bytes_with_buffers = uint64_t(std::max<int64_t>(0, impl_->bytes.load()));
}

EmbreeScene::~EmbreeScene() {
  if (impl_->scene) rtcReleaseScene(impl_->scene);
  if (impl_->device) rtcReleaseDevice(impl_->device);
}

std::string EmbreeScene::version() {
  return std::to_string(RTC_VERSION_MAJOR) + "." + std::to_string(RTC_VERSION_MINOR) + "." +
         std::to_string(RTC_VERSION_PATCH);
}

void EmbreeScene::trace(const Ray* rays, Hit* hits, uint64_t count, bool any_hit, int packet, unsigned threads) const {
  RTCScene scene = impl_->scene;
  const float inf = std::numeric_limits<float>::infinity();
  auto one = [&](uint64_t first, uint64_t end) {
    RTCIntersectContext context;
    rtcInitIntersectContext(&context);
    for (uint64_t i = first; i < end; ++i) {
      const Ray& r = rays[i];
      RTCRayHit rh;
      rh.ray.org_x = r.org[0], rh.ray.org_y = r.org[1], rh.ray.org_z = r.org[2];
      rh.ray.dir_x = r.dir[0], rh.ray.dir_y = r.dir[1], rh.ray.dir_z = r.dir[2];
      rh.ray.tnear = r.tmin, rh.ray.tfar = r.tmax, rh.ray.time = 0, rh.ray.mask = ~0u, rh.ray.id = 0, rh.ray.flags = 0;
      if (any_hit) {
        rtcOccluded1(scene, &context, &rh.ray);
        const bool occluded = rh.ray.tfar < 0;  // Embree sets tfar to -inf when occluded
        hits[i] = Hit{occluded ? 0.0f : inf, 0, 0, occluded ? 0u : kInvalidId};
        continue;
      }
      rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
      rh.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
      rtcIntersect1(scene, &context, &rh);
      const bool hit = rh.hit.geomID != RTC_INVALID_GEOMETRY_ID;
      hits[i] = Hit{hit ? rh.ray.tfar : inf, rh.hit.u, rh.hit.v, hit ? rh.hit.primID : kInvalidId};
    }
  };
  auto eight = [&](uint64_t first, uint64_t end) {
    RTCIntersectContext context;
    rtcInitIntersectContext(&context);
    for (uint64_t base = first; base < end; base += 8) {
      alignas(32) int valid[8];
      alignas(32) RTCRayHit8 rh;
      for (int k = 0; k < 8; ++k) {
        const uint64_t i = base + uint64_t(k);
        valid[k] = i < end ? -1 : 0;
        const Ray& r = rays[i < end ? i : first];
        rh.ray.org_x[k] = r.org[0], rh.ray.org_y[k] = r.org[1], rh.ray.org_z[k] = r.org[2];
        rh.ray.dir_x[k] = r.dir[0], rh.ray.dir_y[k] = r.dir[1], rh.ray.dir_z[k] = r.dir[2];
        rh.ray.tnear[k] = r.tmin, rh.ray.tfar[k] = r.tmax, rh.ray.time[k] = 0, rh.ray.mask[k] = ~0u;
        rh.ray.id[k] = 0, rh.ray.flags[k] = 0;
        rh.hit.geomID[k] = RTC_INVALID_GEOMETRY_ID;
        rh.hit.instID[0][k] = RTC_INVALID_GEOMETRY_ID;
      }
      if (any_hit)
        rtcOccluded8(valid, scene, &context, &rh.ray);
      else
        rtcIntersect8(valid, scene, &context, &rh);
      for (int k = 0; k < 8 && base + uint64_t(k) < end; ++k) {
        const uint64_t i = base + uint64_t(k);
        if (any_hit) {
          const bool occluded = rh.ray.tfar[k] < 0;
          hits[i] = Hit{occluded ? 0.0f : inf, 0, 0, occluded ? 0u : kInvalidId};
        } else {
          const bool hit = rh.hit.geomID[k] != RTC_INVALID_GEOMETRY_ID;
          hits[i] = Hit{hit ? rh.ray.tfar[k] : inf, rh.hit.u[k], rh.hit.v[k], hit ? rh.hit.primID[k] : kInvalidId};
        }
      }
    }
  };
  if (packet == 8)
    parallel_chunks(count, threads, eight);
  else
    parallel_chunks(count, threads, one);
}

}  // namespace qbvh16::bench
