// device_scene.cu - upload and the trace kernel of the CUDA runtime.
#include <algorithm>
#include <cstring>
#include <utility>

#include "mapped_file.h"
#include "qbvh16/cuda/device_scene.h"
#include "qbvh16/cuda/device_trace.cuh"
#include "qbvh16/detail/instance_traversal.h"

namespace qbvh16::cuda {
namespace {

constexpr int kBlockSize = 128;
constexpr unsigned kFullWarp = 0xffffffffu;
// A warp takes new rays once this many of its threads have finished theirs (or all have).
constexpr int kRefillThreads = 8;

// Persistent threads: a grid that fills the GPU once, each warp taking rays from one counter of
// the launch (next_ray) as its threads free up. A thread whose ray has ended does not idle until
// its warp's slowest ray is done: once kRefillThreads threads of the warp are free, the warp
// takes that many more rays, consecutive ones (neighbouring pixels stay together). Incoherent
// rays differ widely in cost, and without refilling most of a warp's threads sit idle most of
// the time (Nsight Compute measured 4 to 6 active threads of 32); with fixed shares per warp
// instead of the counter, the warps that drew cheap rays ended early (achieved occupancy 34% of
// 50%). On an H200 the counter alone gave incoherent rays 2-13% more rays a second, and cost
// coherent camera rays 4-12% (bench/gpu/h200-2026-12-22-counter-speculation.md; perhaps the
// counter's allocation per launch, on launches of a third of a millisecond: from the default
// pool, which gives its memory back at every synchronization; the scene's own pool keeps it,
// bench/gpu/h200-2026-12-24-counter-pool.md). The counter is the launch's own
// (DeviceScene::trace allocates it on the stream), so concurrent launches on several streams
// need nothing extra. The kernel only schedules: each ray is the kernel's
// traversal T (traverse.h: Traversal or WideTraversal), started, advanced round by round and
// finished by the calls trace_world makes on the CPU, hence the same hits, whoever takes it.
//
// At most 80 registers a thread (six blocks of 128 on each multiprocessor). With 64 (eight
// blocks) the wide traversal spilled; once its rounds stopped waiting for a warp's last thread
// (WideTraversal::advance), 80 measured 2-17% faster on the wide and clustered files than 64,
// float mode unchanged; 96 about as 80, 128 slower on shadow rays
// (bench/gpu/h200-2026-12-25-rounds.md, H100 calls). The earlier 64 was chosen when more warps
// to hide memory latency with measured faster than the spills.
// The votes of a warp's threads (WideTraversal::advance): whether any of them still needs leaf
// work, and whether at least so many of them have some condition. Every thread of the warp calls
// advance, those without a ray too (T::idle()).
struct WarpVote {
  __device__ bool operator()(bool need) const { return __any_sync(kFullWarp, need); }
  __device__ bool at_least(bool x, int threads) const { return __popc(__ballot_sync(kFullWarp, x)) >= threads; }
};

template <class T>
__global__ void __launch_bounds__(kBlockSize, 6) trace_kernel(SceneView scene, const Ray* __restrict__ rays, Hit* __restrict__ hits,
                             uint64_t count, bool any_hit, unsigned long long* next_ray) {
  const unsigned lane = threadIdx.x & 31u;
  StackEntry stack[T::kStackSize];
  T t;
  if constexpr (T::kVotes) t.idle();
  uint64_t index = 0;
  bool busy = false;
  bool rays_left = true;  // the same in every thread of the warp
  for (;;) {
    const unsigned idle = __ballot_sync(kFullWarp, !busy);
    if (rays_left && (idle == kFullWarp || __popc(idle) >= kRefillThreads)) {
      unsigned long long first = 0;
      if (lane == 0) first = atomicAdd(next_ray, static_cast<unsigned long long>(__popc(idle)));
      first = __shfl_sync(kFullWarp, first, 0);
      rays_left = first + __popc(idle) < count;
      if (!busy) {
        index = first + __popc(idle & ((1u << lane) - 1u));  // the idle threads in lane order
        if (index < count) {
          start_world(t, scene, rays[index], any_hit);
          busy = true;
        }
      }
    }
    if (__all_sync(kFullWarp, !busy)) return;  // all idle: the refill above found no ray left
    if constexpr (T::kVotes)
      t.advance(scene, stack, WarpVote{});
    else if (busy)
      t.advance(scene, stack);
    if (busy && t.done) {
      hits[index] = world_hit(t, scene, rays[index]);
      busy = false;
    }
  }
}

// An instanced scene's rays, one a thread, over a grid-stride loop: each ray's two levels run
// in its thread (instance_traversal.h), so a warp's threads wait for its slowest ray. (The
// one-level kernel's round-by-round scheduling would have to step the object's traversal inside
// the instance tree's; not done yet.)
__global__ void __launch_bounds__(kBlockSize) trace_instances_kernel(InstancedView scene, const Ray* __restrict__ rays,
                                                                     InstanceHit* __restrict__ hits, uint64_t count,
                                                                     bool any_hit) {
  const uint64_t stride = uint64_t(gridDim.x) * blockDim.x;
  for (uint64_t i = uint64_t(blockIdx.x) * blockDim.x + threadIdx.x; i < count; i += stride)
    hits[i] = trace_instances(scene, rays[i], any_hit);
}

// Enough blocks to fill every multiprocessor once (the kernel's occupancy), or fewer for few rays.
template <class T>
unsigned persistent_blocks(uint64_t count) {
  int device = 0, multiprocessors = 0, per_multiprocessor = 0;
  check(cudaGetDevice(&device), "cudaGetDevice");
  check(cudaDeviceGetAttribute(&multiprocessors, cudaDevAttrMultiProcessorCount, device), "cudaDeviceGetAttribute");
  check(cudaOccupancyMaxActiveBlocksPerMultiprocessor(&per_multiprocessor, trace_kernel<T>, kBlockSize, 0),
        "cudaOccupancyMaxActiveBlocksPerMultiprocessor");
  const uint64_t needed = (count + kBlockSize - 1) / kBlockSize;
  const uint64_t full = uint64_t(multiprocessors) * uint64_t(per_multiprocessor > 0 ? per_multiprocessor : 1);
  return unsigned(needed < full ? needed : full);
}

template <class T>
void launch(const SceneView& view, const Ray* rays, Hit* hits, uint64_t count, bool any_hit,
            unsigned long long* next_ray, cudaStream_t stream) {
  trace_kernel<T><<<persistent_blocks<T>(count), kBlockSize, 0, stream>>>(view, rays, hits, count, any_hit, next_ray);
}

// The same pointer, moved from the host image to the device copy.
template <class T>
const T* rebase(const T* host, const uint8_t* host_base, const uint8_t* device_base) {
  if (!host) return nullptr;
  return reinterpret_cast<const T*>(device_base + (reinterpret_cast<const uint8_t*>(host) - host_base));
}

}  // namespace

void check(cudaError_t status, const char* what) {
  if (status != cudaSuccess) throw CudaError(std::string(what) + ": " + cudaGetErrorString(status));
}

namespace {

// A host view of a file image at host_base, moved to its device copy at device_base.
SceneView rebased(const SceneView& h, const uint8_t* host_base, const uint8_t* device_base) {
  SceneView v = h;
  v.pairs_q16 = rebase(h.pairs_q16, host_base, device_base);
  v.leaf_decode = rebase(h.leaf_decode, host_base, device_base);
  v.quads = rebase(h.quads, host_base, device_base);
  v.pairs_f32 = rebase(h.pairs_f32, host_base, device_base);
  v.triangles = rebase(h.triangles, host_base, device_base);
  v.leaf_begin = rebase(h.leaf_begin, host_base, device_base);
  v.lattice = rebase(h.lattice, host_base, device_base);
  v.leaf_lattice = rebase(h.leaf_lattice, host_base, device_base);
  v.leaf_high_begin = rebase(h.leaf_high_begin, host_base, device_base);
  v.quads_high = rebase(h.quads_high, host_base, device_base);
  v.wide_nodes = rebase(h.wide_nodes, host_base, device_base);
  v.cluster_headers = rebase(h.cluster_headers, host_base, device_base);
  v.cluster_data = rebase(h.cluster_data, host_base, device_base);
  v.material_ids = rebase(h.material_ids, host_base, device_base);
  v.cluster_materials = rebase(h.cluster_materials, host_base, device_base);
  return v;
}

}  // namespace

void DeviceScene::rebase_view(const FileCheck& h, const uint8_t* host_base) {
  const auto* device_base = static_cast<const uint8_t*>(memory_);
  view_ = rebased(h.view, host_base, device_base);
  instanced_ = h.view.instanced;
  if (!instanced_) return;
  // The objects' views point into the same one upload: the objects are inside the file.
  std::vector<SceneView> objects;
  for (const FileCheck& o : h.objects) objects.push_back(rebased(o.view, host_base, device_base));
  check(cudaMalloc(&object_views_, objects.size() * sizeof(SceneView)), "cudaMalloc (object views)");
  check(cudaMemcpy(object_views_, objects.data(), objects.size() * sizeof(SceneView), cudaMemcpyHostToDevice),
        "cudaMemcpy (object views)");
  instanced_view_ = qbvh16::instanced_view(h, static_cast<const SceneView*>(object_views_));
  instanced_view_.pairs = rebase(h.view.pairs_f32, host_base, device_base);
  instanced_view_.instances = rebase(h.instances, host_base, device_base);
}

DeviceScene DeviceScene::upload(const Scene& scene) {
  DeviceScene d;
  d.bytes_ = scene.file_size();
  check(cudaMalloc(&d.memory_, d.bytes_), "cudaMalloc (scene)");
  check(cudaMemcpy(d.memory_, scene.file_bytes(), d.bytes_, cudaMemcpyHostToDevice), "cudaMemcpy (scene)");
  d.rebase_view(scene.file_check(), scene.file_bytes());
  d.create_counter_pool();
  return d;
}

void DeviceScene::create_counter_pool() {
  int device = 0;
  check(cudaGetDevice(&device), "cudaGetDevice");
  cudaMemPoolProps props{};
  props.allocType = cudaMemAllocationTypePinned;
  props.location.type = cudaMemLocationTypeDevice;
  props.location.id = device;
  check(cudaMemPoolCreate(&counter_pool_, &props), "cudaMemPoolCreate (ray counters)");
  uint64_t keep = UINT64_MAX;  // never hand the pool's memory back while the scene lives
  check(cudaMemPoolSetAttribute(counter_pool_, cudaMemPoolAttrReleaseThreshold, &keep),
        "cudaMemPoolSetAttribute (ray counters)");
}

namespace {

// The upload's CUDA resources: two pinned halves, a stream and an event per half. Released
// in every case, an exception halfway included (cudaFreeHost waits for pending copies).
struct Staging {
  uint8_t* half[2] = {nullptr, nullptr};
  cudaEvent_t copied[2] = {nullptr, nullptr};
  bool pending[2] = {false, false};
  cudaStream_t stream = nullptr;
  uint64_t half_bytes = 0;

  explicit Staging(uint64_t bytes) : half_bytes(bytes) {
    check(cudaStreamCreateWithFlags(&stream, cudaStreamNonBlocking), "cudaStreamCreate (upload)");
    for (int k = 0; k < 2; ++k) {
      check(cudaMallocHost(reinterpret_cast<void**>(&half[k]), half_bytes), "cudaMallocHost (staging)");
      check(cudaEventCreateWithFlags(&copied[k], cudaEventDisableTiming), "cudaEventCreate (upload)");
    }
  }
  ~Staging() {
    if (stream) cudaStreamSynchronize(stream);
    for (int k = 0; k < 2; ++k) {
      if (copied[k]) cudaEventDestroy(copied[k]);
      if (half[k]) cudaFreeHost(half[k]);
    }
    if (stream) cudaStreamDestroy(stream);
  }
  Staging(const Staging&) = delete;
  Staging& operator=(const Staging&) = delete;
};

}  // namespace

DeviceScene DeviceScene::load(const std::string& path, const DeviceLoadOptions& options) {
  const MappedFile file = MappedFile::open(path);
  const FileCheck checked = check_file(file.data(), file.size(), options.check);
  if (!checked.ok()) throw LoadError(check_failure_message(path, checked));
  file.release(0, file.size());  // the checks' pages: the upload reads them again in order

  DeviceScene d;
  d.bytes_ = file.size();
  check(cudaMalloc(&d.memory_, d.bytes_), "cudaMalloc (scene)");  // > 0: the file passed its checks
  // Halves of whole pages, at least one, at most what the file needs.
  constexpr uint64_t kPage = 4096;
  uint64_t half = std::max<uint64_t>(options.staging_bytes / 2 / kPage, 1) * kPage;
  half = std::min<uint64_t>(half, (d.bytes_ + kPage - 1) / kPage * kPage);
  Staging staging(half);
  d.staging_bytes_ = 2 * staging.half_bytes;
  auto* device = static_cast<uint8_t*>(d.memory_);
  int k = 0;
  for (uint64_t offset = 0; offset < d.bytes_; offset += staging.half_bytes, k ^= 1) {
    const uint64_t n = std::min(staging.half_bytes, d.bytes_ - offset);
    if (staging.pending[k]) check(cudaEventSynchronize(staging.copied[k]), "cudaEventSynchronize (upload)");
    std::memcpy(staging.half[k], file.data() + offset, n);  // the disk read, overlapping the other half's copy
    file.release(offset, n);
    check(cudaMemcpyAsync(device + offset, staging.half[k], n, cudaMemcpyHostToDevice, staging.stream),
          "cudaMemcpyAsync (scene)");
    check(cudaEventRecord(staging.copied[k], staging.stream), "cudaEventRecord (upload)");
    staging.pending[k] = true;
  }
  check(cudaStreamSynchronize(staging.stream), "cudaStreamSynchronize (upload)");
  d.rebase_view(checked, file.data());
  d.create_counter_pool();
  return d;
}

DeviceScene::DeviceScene(DeviceScene&& o) noexcept
    : memory_(std::exchange(o.memory_, nullptr)), counter_pool_(std::exchange(o.counter_pool_, nullptr)),
      bytes_(std::exchange(o.bytes_, 0)), staging_bytes_(std::exchange(o.staging_bytes_, 0)), view_(o.view_),
      instanced_(o.instanced_), object_views_(std::exchange(o.object_views_, nullptr)),
      instanced_view_(o.instanced_view_) {}

DeviceScene& DeviceScene::operator=(DeviceScene&& o) noexcept {
  if (this != &o) {
    if (memory_) cudaFree(memory_);
    if (object_views_) cudaFree(object_views_);
    if (counter_pool_) cudaMemPoolDestroy(counter_pool_);
    memory_ = std::exchange(o.memory_, nullptr);
    object_views_ = std::exchange(o.object_views_, nullptr);
    instanced_ = o.instanced_;
    instanced_view_ = o.instanced_view_;
    counter_pool_ = std::exchange(o.counter_pool_, nullptr);
    bytes_ = std::exchange(o.bytes_, 0);
    staging_bytes_ = std::exchange(o.staging_bytes_, 0);
    view_ = o.view_;
  }
  return *this;
}

DeviceScene::~DeviceScene() {
  if (memory_) cudaFree(memory_);
  if (object_views_) cudaFree(object_views_);
  // Counters still in use by launches in flight are released when those finish.
  if (counter_pool_) cudaMemPoolDestroy(counter_pool_);
}

void DeviceScene::trace(const Ray* device_rays, Hit* device_hits, uint64_t count, bool any_hit,
                        cudaStream_t stream) const {
  if (count == 0) return;
  if (instanced_) {
    trace_instances_as_hits(device_rays, device_hits, count, any_hit, stream);
    return;
  }
  // The launch's ray counter, in stream order: allocated (from the scene's pool), zeroed, used
  // and freed on `stream`.
  unsigned long long* next_ray = nullptr;
  check(cudaMallocFromPoolAsync(reinterpret_cast<void**>(&next_ray), sizeof *next_ray, counter_pool_, stream),
        "cudaMallocFromPoolAsync (ray counter)");
  cudaError_t status = cudaMemsetAsync(next_ray, 0, sizeof *next_ray, stream);
  if (status == cudaSuccess) {
    with_traversal(view_, [&](auto kind) {
      launch<typename decltype(kind)::type>(view_, device_rays, device_hits, count, any_hit, next_ray, stream);
    });
    status = cudaGetLastError();
  }
  cudaFreeAsync(next_ray, stream);
  check(status, "trace kernel launch");
}

namespace {

// Host rays through the GPU: copied in, traced by launch(device rays, device hits), the hits
// (Hit or InstanceHit) copied out; synchronous.
template <class H, class Launch>
std::vector<H> through_device(const std::vector<Ray>& rays, const Launch& launch) {
  std::vector<H> hits(rays.size());
  if (rays.empty()) return hits;
  Ray* d_rays = nullptr;
  H* d_hits = nullptr;
  try {
    check(cudaMalloc(&d_rays, rays.size() * sizeof(Ray)), "cudaMalloc (rays)");
    check(cudaMalloc(&d_hits, hits.size() * sizeof(H)), "cudaMalloc (hits)");
    check(cudaMemcpy(d_rays, rays.data(), rays.size() * sizeof(Ray), cudaMemcpyHostToDevice), "cudaMemcpy (rays)");
    launch(d_rays, d_hits);
    check(cudaMemcpy(hits.data(), d_hits, hits.size() * sizeof(H), cudaMemcpyDeviceToHost), "cudaMemcpy (hits)");
  } catch (...) {
    cudaFree(d_rays);
    cudaFree(d_hits);
    throw;
  }
  cudaFree(d_rays);
  cudaFree(d_hits);
  return hits;
}

}  // namespace

std::vector<Hit> DeviceScene::trace(const std::vector<Ray>& rays, bool any_hit) const {
  return through_device<Hit>(rays, [&](const Ray* r, Hit* h) { trace(r, h, rays.size(), any_hit, nullptr); });
}

namespace {

// An instanced scene's hits as plain Hit records, in place: the InstanceHit array is written
// first, into scratch memory, and copied down without its instance field.
__global__ void drop_instances_kernel(const InstanceHit* __restrict__ in, Hit* __restrict__ out, uint64_t count) {
  const uint64_t stride = uint64_t(gridDim.x) * blockDim.x;
  for (uint64_t i = uint64_t(blockIdx.x) * blockDim.x + threadIdx.x; i < count; i += stride)
    out[i] = Hit{in[i].t, in[i].u, in[i].v, in[i].prim};
}

// Blocks enough to fill the GPU with the grid-stride kernels, or fewer for few rays.
unsigned grid_stride_blocks(uint64_t count) {
  int device = 0, multiprocessors = 0;
  check(cudaGetDevice(&device), "cudaGetDevice");
  check(cudaDeviceGetAttribute(&multiprocessors, cudaDevAttrMultiProcessorCount, device), "cudaDeviceGetAttribute");
  const uint64_t needed = (count + kBlockSize - 1) / kBlockSize;
  const uint64_t full = uint64_t(multiprocessors) * 16;
  return unsigned(needed < full ? needed : full);
}

// One-level hits as instance 0's (a one-level file traced by trace_instances).
__global__ void add_instance_kernel(const Hit* __restrict__ in, InstanceHit* __restrict__ out, uint64_t count) {
  const uint64_t stride = uint64_t(gridDim.x) * blockDim.x;
  for (uint64_t i = uint64_t(blockIdx.x) * blockDim.x + threadIdx.x; i < count; i += stride) {
    const Hit h = in[i];
    out[i] = InstanceHit{h.t, h.u, h.v, h.prim, h.prim == kInvalidId ? kInvalidId : 0u};
  }
}

}  // namespace

void DeviceScene::trace_instances_as_hits(const Ray* device_rays, Hit* device_hits, uint64_t count, bool any_hit,
                                          cudaStream_t stream) const {
  InstanceHit* scratch = nullptr;
  check(cudaMallocFromPoolAsync(reinterpret_cast<void**>(&scratch), count * sizeof(InstanceHit), counter_pool_, stream),
        "cudaMallocFromPoolAsync (instance hits)");
  trace_instances_kernel<<<grid_stride_blocks(count), kBlockSize, 0, stream>>>(instanced_view_, device_rays, scratch,
                                                                               count, any_hit);
  drop_instances_kernel<<<grid_stride_blocks(count), kBlockSize, 0, stream>>>(scratch, device_hits, count);
  const cudaError_t status = cudaGetLastError();
  cudaFreeAsync(scratch, stream);
  check(status, "trace kernel launch (instanced)");
}

void DeviceScene::trace_instances(const Ray* device_rays, InstanceHit* device_hits, uint64_t count, bool any_hit,
                                  cudaStream_t stream) const {
  if (count == 0) return;
  if (instanced_) {
    trace_instances_kernel<<<grid_stride_blocks(count), kBlockSize, 0, stream>>>(instanced_view_, device_rays,
                                                                                 device_hits, count, any_hit);
    check(cudaGetLastError(), "trace kernel launch (instanced)");
    return;
  }
  Hit* scratch = nullptr;
  check(cudaMallocFromPoolAsync(reinterpret_cast<void**>(&scratch), count * sizeof(Hit), counter_pool_, stream),
        "cudaMallocFromPoolAsync (hits)");
  try {
    trace(device_rays, scratch, count, any_hit, stream);
  } catch (...) {
    cudaFreeAsync(scratch, stream);
    throw;
  }
  add_instance_kernel<<<grid_stride_blocks(count), kBlockSize, 0, stream>>>(scratch, device_hits, count);
  const cudaError_t status = cudaGetLastError();
  cudaFreeAsync(scratch, stream);
  check(status, "instance id kernel launch");
}

std::vector<InstanceHit> DeviceScene::trace_instances(const std::vector<Ray>& rays, bool any_hit) const {
  return through_device<InstanceHit>(rays, [&](const Ray* r, InstanceHit* h) {
    trace_instances(r, h, rays.size(), any_hit, nullptr);
  });
}

}  // namespace qbvh16::cuda
