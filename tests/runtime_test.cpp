// runtime_test.cpp - the CPU traversal against brute force, to the bit, on real meshes.
//
// Brute force intersects every triangle the file holds, decoded by Scene::triangle(), with the
// same triangle test and tie rule. The BVH may only prune: any difference in t, u, v or id is
// a box that was not conservative or a traversal bug.
#include <gtest/gtest.h>

#include <atomic>
#include <cmath>
#include <condition_variable>
#include <cstring>
#include <mutex>
#include <random>
#include <thread>

#include "qbvh16/detail/decode.h"
#include "qbvh16/detail/intersect.h"
#include "qbvh16/detail/traverse.h"
#include "qbvh16/splitmix64.h"
#include "rays.h"
#include "test_util.h"
#include "trace_batch.h"

namespace qbvh16::test {
namespace {


struct Case {
  compiler::Mode mode;
  uint32_t leaf_size;
  double max_error_relative = 0;  // watertight: a budget tight enough to make precise leaves
  compiler::FramePolicy frame = compiler::FramePolicy::Auto;  // Always: rays go through the frame
  uint32_t node_width = 0;  // watertight: wide nodes of this width (format 1.3); 0 = pairs
  bool clusters = false;    // wide nodes: clustered leaves (format 1.4)
};

// Test names print the case, not its bytes (padding included, which differ between builds).
void PrintTo(const Case& c, std::ostream* os) {
  *os << compiler::mode_name(c.mode) << " leaf " << c.leaf_size;
  if (c.max_error_relative > 0) *os << " budget " << c.max_error_relative;
  if (c.frame == compiler::FramePolicy::Always) *os << " framed";
  if (c.node_width) *os << " wide " << c.node_width;
  if (c.clusters) *os << " clusters";
}

class TraversalMatchesBruteForce : public ::testing::TestWithParam<Case> {};

TEST_P(TraversalMatchesBruteForce, OnFandiskAllRayKinds) {
  const compiler::SourceMesh mesh = compiler::import_mesh(cgal_mesh("fandisk.off"));
  compiler::CompileOptions o;
  o.mode = GetParam().mode;
  o.leaf_size = GetParam().leaf_size;
  o.max_error_relative = GetParam().max_error_relative;
  o.frame = GetParam().frame;
  o.nodes = GetParam().node_width != 0 ? compiler::NodeLayout::Wide : compiler::NodeLayout::Pairs;
  o.node_width = GetParam().node_width ? GetParam().node_width : 8;
  o.leaves = GetParam().clusters ? compiler::LeafLayout::Clusters : compiler::LeafLayout::Quads;
  compiler::CompileStats stats;
  const std::vector<uint8_t> bytes = compiler::compile_mesh(mesh, o, &stats);
  if (o.max_error_relative > 0) {
    // Clusters hold the budget's offsets in wider fields instead.
    if (!GetParam().clusters) {
      EXPECT_GT(stats.precise_leaves, 0u) << "the budget should force some leaves precise";
    }
    EXPECT_LE(stats.max_vertex_error_relative, o.max_error_relative);
  }
  const Scene scene = Scene::from_bytes(bytes.data(), bytes.size(), "fandisk");
  const FileHeader& h = scene.header();
  std::vector<Ray> rays = tools::camera_rays(tools::auto_camera(h.scene_min, h.scene_max), 64, 48);
  const std::vector<Ray> random = tools::random_rays(h.scene_min, h.scene_max, 3000, 3);
  const std::vector<Ray> features = tools::feature_rays(scene, 3000, 7);
  rays.insert(rays.end(), random.begin(), random.end());
  rays.insert(rays.end(), features.begin(), features.end());
  uint64_t hits = 0, mismatches = 0;
  for (const Ray& ray : rays) {
    const Hit expected = brute_force(scene, ray);
    hits += expected.prim != kInvalidId;
    const Hit got = scene.intersect(ray);
    if (!same_bits(expected, got) && ++mismatches <= 5)
      ADD_FAILURE() << "ray (" << ray.org[0] << " " << ray.org[1] << " " << ray.org[2] << ") dir (" << ray.dir[0]
                    << " " << ray.dir[1] << " " << ray.dir[2] << "): bvh t=" << got.t << " id=" << got.prim
                    << ", brute force t=" << expected.t << " id=" << expected.prim;
    // Any-hit finds a hit exactly when there is one, and what it reports is a real hit.
    const Hit any = scene.occluded(ray);
    ASSERT_EQ(any.prim == kInvalidId, expected.prim == kInvalidId);
    if (any.prim != kInvalidId) {
      ASSERT_GE(any.t, expected.t);
    }
  }
  EXPECT_EQ(mismatches, 0u);
  EXPECT_GT(hits, rays.size() / 4) << "the ray sets should mostly hit the mesh";
}

INSTANTIATE_TEST_SUITE_P(Modes, TraversalMatchesBruteForce,
                         ::testing::Values(Case{compiler::Mode::Paper, 16}, Case{compiler::Mode::Paper, 1},
                                           Case{compiler::Mode::Watertight, 16}, Case{compiler::Mode::Watertight, 2},
                                           Case{compiler::Mode::Watertight, 16, 4e-7},
                                           Case{compiler::Mode::Paper, 32}, Case{compiler::Mode::Float, 4},
                                           Case{compiler::Mode::Float, 1},
                                           Case{compiler::Mode::Paper, 16, 0, compiler::FramePolicy::Always},
                                           Case{compiler::Mode::Watertight, 16, 0, compiler::FramePolicy::Always},
                                           Case{compiler::Mode::Float, 4, 0, compiler::FramePolicy::Always},
                                           // Wide nodes (format 1.3): Scene::intersect and trace
                                           // both walk the file's nodes.
                                           Case{compiler::Mode::Watertight, 4, 0, compiler::FramePolicy::Auto, 8},
                                           Case{compiler::Mode::Watertight, 1, 0, compiler::FramePolicy::Auto, 8},
                                           Case{compiler::Mode::Watertight, 4, 0, compiler::FramePolicy::Auto, 4},
                                           Case{compiler::Mode::Watertight, 3, 4e-7, compiler::FramePolicy::Auto, 8},
                                           Case{compiler::Mode::Watertight, 4, 0, compiler::FramePolicy::Always, 8},
                                           // Clustered leaves (format 1.4).
                                           Case{compiler::Mode::Watertight, 4, 0, compiler::FramePolicy::Auto, 8, true},
                                           Case{compiler::Mode::Watertight, 1, 0, compiler::FramePolicy::Auto, 8, true},
                                           Case{compiler::Mode::Watertight, 16, 0, compiler::FramePolicy::Auto, 4, true},
                                           Case{compiler::Mode::Watertight, 3, 4e-7, compiler::FramePolicy::Auto, 8, true},
                                           Case{compiler::Mode::Watertight, 4, 0, compiler::FramePolicy::Always, 8, true}));

// A warp's vote as one thread of it meets it: the other threads still need leaf work three
// times in four (so the thread visits nodes speculatively while it has leaf work), whatever
// this thread needs.
struct BusyWarp {
  SplitMix64* rng;
  bool operator()(bool need) const { return need || rng->next() % 4 != 0; }
  // Enough threads have quads left: this one's quads go on, or it waits (half the time), or
  // the round ends, with or without quads of this thread left (the others went back to nodes).
  bool at_least(bool x, int) const { return rng->next() % 2 != 0 && (x || rng->next() % 2 != 0); }
};

// The GPU's step form run as in a warp whose other threads keep it visiting nodes (BusyWarp);
// *kept_later counts the rays for which it kept a node's leaves for later (speculation).
template <class Layout>
Hit trace_in_busy_warp(const SceneView& s, const Ray& ray, bool any_hit, SplitMix64& rng, uint64_t* kept_later) {
  using T = WideTraversal<Layout, true>;
  StackEntry stack[T::kStackSize];
  T t;
  start_world(t, s, ray, any_hit);
  bool later = false;
  while (!t.done) {
    t.advance(s, stack, BusyWarp{&rng});
    later |= t.later_slots != 0;
  }
  *kept_later += later;
  return world_hit(t, s, ray);
}

// The GPU's form of the wide traversal (kLeafSteps: a node's leaves tested one quad a step
// after the node, in slot order; in a warp, nodes visited speculatively meanwhile) against the
// CPU's (in the node's step, four or eight quads at a time): the same closest hit and the same
// any-hit, to the bit, on wide files with 16-bit, precise and framed leaves, and clustered
// ones, for camera, diffuse, shadow and edge rays.
template <class Layout>
void expect_leaf_steps_give_the_cpu_forms_hits(compiler::LeafLayout leaves) {
  struct File {
    const char* mesh;
    double max_error_relative;
    compiler::FramePolicy frame;
  };
  for (const File f : {File{"armadillo.off", 0, compiler::FramePolicy::Auto},
                       File{"fandisk.off", 4e-7, compiler::FramePolicy::Auto},
                       File{"fandisk.off", 0, compiler::FramePolicy::Always}}) {
    compiler::CompileOptions o;
    o.max_error_relative = f.max_error_relative;
    o.frame = f.frame;
    o.leaves = leaves;
    const std::vector<uint8_t> bytes = compiler::compile_mesh(compiler::import_mesh(cgal_mesh(f.mesh)), o, nullptr);
    const Scene scene = Scene::from_bytes(bytes.data(), bytes.size(), f.mesh);
    const SceneView& s = scene.view();
    ASSERT_NE(s.wide_nodes, nullptr) << "the default layout is wide nodes";
    ASSERT_EQ(s.cluster_headers != nullptr, leaves == compiler::LeafLayout::Clusters);
    const FileHeader& h = scene.header();
    std::vector<Ray> rays = tools::camera_rays(tools::auto_camera(h.scene_min, h.scene_max), 64, 48);
    for (const std::vector<Ray>& more : {tools::diffuse_rays(scene, 64, 48, 6000, 3), tools::shadow_rays(scene, 64, 48, 6000, 4),
                                         tools::feature_rays(scene, 6000, 5)})
      rays.insert(rays.end(), more.begin(), more.end());
    uint64_t hits = 0, kept_later = 0;
    SplitMix64 rng{7};
    for (const bool any_hit : {false, true})
      for (const Ray& ray : rays) {
        const Hit cpu = trace_world<WideTraversal<Layout, false>>(s, ray, any_hit);
        const Hit steps = trace_world<WideTraversal<Layout, true>>(s, ray, any_hit);
        const Hit warp = trace_in_busy_warp<Layout>(s, ray, any_hit, rng, &kept_later);
        hits += cpu.prim != kInvalidId;
        ASSERT_TRUE(same_bits(cpu, steps) && same_bits(cpu, warp))
            << f.mesh << (any_hit ? " any" : " closest") << " hit: ray (" << ray.org[0] << " " << ray.org[1] << " "
            << ray.org[2] << ") dir (" << ray.dir[0] << " " << ray.dir[1] << " " << ray.dir[2] << "): cpu form t=" << cpu.t
            << " id=" << cpu.prim << ", leaf steps t=" << steps.t << " id=" << steps.prim << ", in a busy warp t=" << warp.t
            << " id=" << warp.prim;
      }
    EXPECT_GT(hits, rays.size() / 2) << f.mesh << ": the ray sets should mostly hit";
    EXPECT_GT(kept_later, rays.size() / 10) << f.mesh << ": speculation should often keep a second node's leaves";
  }
}

// A warp's threads in lockstep, as the CUDA kernel runs them: a vote returns once every thread
// of the group has cast it, with all of their answers (a ballot). Each thread is a std::thread,
// so a traversal that cast more or fewer votes in one thread than in another would hang here,
// as it would deadlock a warp.
class LockstepGroup {
 public:
  explicit LockstepGroup(int threads) : threads_(threads) {}

  uint32_t ballot(int lane, bool x) {
    std::unique_lock<std::mutex> lock(mutex_);
    const uint64_t generation = generation_;
    pending_ |= uint32_t(x) << lane;
    if (++arrived_ == threads_) {
      result_ = pending_;
      pending_ = 0;
      arrived_ = 0;
      ++generation_;
      ++ballots_;
      cast_.notify_all();
    } else {
      cast_.wait(lock, [&] { return generation_ != generation; });
    }
    return result_;  // not overwritten before every thread has read it: the next ballot needs them all
  }
  uint64_t ballots() const { return ballots_; }
  // Phases that ended while a thread still had work of that phase (LockstepVote::at_least).
  std::atomic<uint64_t> cut_short{0};

 private:
  const int threads_;
  std::mutex mutex_;
  std::condition_variable cast_;
  uint64_t generation_ = 0, ballots_ = 0;
  int arrived_ = 0;
  uint32_t pending_ = 0, result_ = 0;
};

// The CUDA kernel's votes (runtime-cuda/src/device_scene.cu, WarpVote) on a LockstepGroup.
struct LockstepVote {
  LockstepGroup* group;
  int lane;
  bool operator()(bool need) const { return group->ballot(lane, need) != 0; }
  bool at_least(bool x, int threads) const {
    const bool enough = __builtin_popcount(group->ballot(lane, x)) >= threads;
    if (x && !enough) ++group->cut_short;
    return enough;
  }
};

// The GPU's step form run by a warp of 32 threads in lockstep, with the kernel's loop: a thread
// takes the next ray when it has none, every thread advances with the warp's real votes (so a
// round's phases end at kWideNodeRoundThreads and kWideQuadRoundThreads threads, not at the
// last one), and the warp stops when all are idle. Every ray's hit is the CPU form's, to the bit.
template <class Layout>
void expect_a_lockstep_warp_gives_the_cpu_forms_hits(compiler::LeafLayout leaves) {
  compiler::CompileOptions o;
  o.leaves = leaves;
  const std::vector<uint8_t> bytes = compiler::compile_mesh(compiler::import_mesh(cgal_mesh("armadillo.off")), o, nullptr);
  const Scene scene = Scene::from_bytes(bytes.data(), bytes.size(), "armadillo.off");
  const SceneView& s = scene.view();
  const FileHeader& h = scene.header();
  constexpr int kWarp = 32;
  for (const bool any_hit : {false, true}) {
    std::vector<Ray> rays = tools::camera_rays(tools::auto_camera(h.scene_min, h.scene_max), 40, 30);
    const std::vector<Ray> more = any_hit ? tools::shadow_rays(scene, 40, 30, 1500, 8) : tools::diffuse_rays(scene, 40, 30, 1500, 9);
    rays.insert(rays.end(), more.begin(), more.end());
    std::vector<Hit> hits(rays.size());
    std::atomic<size_t> next{0};
    LockstepGroup warp(kWarp);
    auto lane = [&](int id) {
      using T = WideTraversal<Layout, true>;
      std::vector<StackEntry> stack(T::kStackSize);
      T t;
      t.idle();
      bool busy = false;
      size_t index = 0;
      for (;;) {
        if (!busy && (index = next.fetch_add(1)) < rays.size()) {
          start_world(t, s, rays[index], any_hit);
          busy = true;
        }
        if (warp.ballot(id, busy) == 0) return;  // every thread idle: no ray left
        t.advance(s, stack.data(), LockstepVote{&warp, id});
        if (busy && t.done) {
          hits[index] = world_hit(t, s, rays[index]);
          busy = false;
        }
      }
    };
    std::vector<std::thread> threads;
    for (int id = 0; id < kWarp; ++id) threads.emplace_back(lane, id);
    for (std::thread& t : threads) t.join();
    uint64_t hit_count = 0;
    for (size_t i = 0; i < rays.size(); ++i) {
      const Hit cpu = trace_world<WideTraversal<Layout, false>>(s, rays[i], any_hit);
      hit_count += cpu.prim != kInvalidId;
      ASSERT_TRUE(same_bits(cpu, hits[i])) << (any_hit ? "any" : "closest") << " hit, ray " << i << ": cpu form t="
                                           << cpu.t << " id=" << cpu.prim << ", warp t=" << hits[i].t
                                           << " id=" << hits[i].prim;
    }
    EXPECT_GT(hit_count, rays.size() / 20) << "the rays should hit";
    EXPECT_GT(warp.ballots(), 4 * rays.size() / kWarp) << "a ray should take the warp several rounds";
    EXPECT_GT(warp.cut_short.load(), rays.size() / 10) << "phases should end while some threads still have work";
  }
}

TEST(WideTraversal, ALockstepWarpGivesTheCpuFormsHits) {
  expect_a_lockstep_warp_gives_the_cpu_forms_hits<WatertightLayout>(compiler::LeafLayout::Quads);
}

TEST(WideTraversal, ALockstepWarpGivesTheCpuFormsHitsOnClusters) {
  expect_a_lockstep_warp_gives_the_cpu_forms_hits<ClusterLayout>(compiler::LeafLayout::Clusters);
}

TEST(WideTraversal, LeafStepsGiveTheCpuFormsHits) {
  expect_leaf_steps_give_the_cpu_forms_hits<WatertightLayout>(compiler::LeafLayout::Quads);
}

TEST(WideTraversal, LeafStepsGiveTheCpuFormsHitsOnClusters) {
  expect_leaf_steps_give_the_cpu_forms_hits<ClusterLayout>(compiler::LeafLayout::Clusters);
}

// occupied_slots (wide_traversal.h, by word arithmetic) is the inner mask and the leaf slots
// with quads, for every pattern of empty slots and quad counts from 1 to 255.
TEST(WideSlabs, OccupiedSlotsAreTheInnerChildrenAndTheLeafSlotsWithQuads) {
  SplitMix64 rng{5};
  for (uint32_t empty = 0; empty < 256; ++empty)
    for (int round = 0; round < 64; ++round) {
      WideNodeQ8 n{};
      n.inner_mask = uint8_t(rng.next());
      uint32_t expected = n.inner_mask;
      for (uint32_t c = 0; c < kWideNodeWidth; ++c) {
        n.leaf_meta[c] = (empty >> c) & 1u ? 0 : uint8_t(1 + rng.next() % 255);
        if (round == 0 && !((empty >> c) & 1u)) n.leaf_meta[c] = uint8_t(c % 2 ? 0x80 : 0x01);  // the bytes' extremes
        expected |= n.leaf_meta[c] != 0 ? 1u << c : 0u;
      }
      ASSERT_EQ(occupied_slots(n), expected) << "empty slots " << empty;
    }
}

// The wide nodes' slab tests (wide_traversal.h) are conservative: the decoded boxes' (the CPU
// form's) and the folded constants' (the step form's: the decode folded into per-node constants,
// the distances widened by a slack). On random nodes of every scale
// (1e-6 to 1e6, origins up to 1e3 node sizes away) and rays aimed at random points of the child
// boxes (corners, edge and face points among them, so many graze), it enters every child box
// that a double-precision slab test on the decoded box (exact to about 2^-50 here) finds the
// ray passing through within [tmin, cull], and enters it no later (the decoded test: up to a
// few ulps). The four-lane forms give the one-child forms' bits.
TEST(WideSlabs, EnterEveryBoxTheRayPassesThroughAndNoLater) {
  SplitMix64 rng{21};
  auto uniform = [&](double lo, double hi) { return lo + (hi - lo) * rng.uniform(); };
  uint64_t checked = 0, narrow = 0;
  for (int trial = 0; trial < 40000; ++trial) {
    WideNodeQ8 n{};
    const double size = std::pow(10.0, uniform(-6.0, 6.0));
    for (int a = 0; a < 3; ++a) {
      n.origin[a] = float(uniform(-1.0, 1.0) * size * std::pow(10.0, uniform(0.0, 3.0)));
      int e = 0;
      std::frexp(size / 255.0, &e);
      n.exponent[a] = int8_t(e + int(rng.next() % 3) - 1);
    }
    for (uint32_t c = 0; c < kWideNodeWidth; ++c) {
      n.leaf_meta[c] = 1;  // occupied
      for (int a = 0; a < 3; ++a) {
        const uint32_t q0 = uint32_t(rng.next() % 256), q1 = uint32_t(rng.next() % 256);
        n.lo[a][c] = uint8_t(std::min(q0, q1));
        n.hi[a][c] = uint8_t(std::max(q0, q1));
      }
    }
    auto decoded = [&](int a, uint8_t q) {
      return decode_box_coordinate<float>(n.origin[a], wide_scale(n.exponent[a]), static_cast<float>(q));
    };
    // A point of child k's box: a corner, a point of an edge or face, or inside.
    const uint32_t k = uint32_t(rng.next() % kWideNodeWidth);
    float target[3], org[3];
    for (int a = 0; a < 3; ++a) {
      const float lo = decoded(a, n.lo[a][k]), hi = decoded(a, n.hi[a][k]);
      const uint64_t pick = rng.next() % 3;
      target[a] = pick == 0 ? lo : pick == 1 ? hi : float(uniform(lo, hi));
      org[a] = float(target[a] + uniform(-1.0, 1.0) * size * std::pow(2.0, uniform(-4.0, 4.0)));
    }
    Ray ray{};
    for (int a = 0; a < 3; ++a) {
      ray.org[a] = org[a];
      ray.dir[a] = target[a] - org[a];
    }
    if (rng.next() % 16 == 0) ray.dir[rng.next() % 3] = 0.0f;  // parallel to an axis's planes
    if (rng.next() % 16 == 0) ray.dir[rng.next() % 3] *= 1e-30f;
    ray.tmin = rng.next() % 4 == 0 ? float(uniform(0.0, 1.0)) : 0.0f;
    ray.tmax = rng.next() % 4 == 0 ? float(uniform(0.5, 2.0)) : kInfinity;
    RayPrecomp r;
    if (!prepare_ray(ray, &r)) continue;
    const float cull = cull_distance(ray.tmax);
    for (const bool folded : {true, false}) {
      float t_entry[kWideNodeWidth], t_lanes[kWideNodeWidth];
      const uint32_t entered = folded ? enter_children_folded<float, 1>(n, r, cull, t_entry)
                                      : enter_children_decoded<float, 1>(n, r, cull, t_entry);
      const uint32_t lanes = folded ? enter_children_folded<Lanes4, 4>(n, r, cull, t_lanes)
                                    : enter_children_decoded<Lanes4, 4>(n, r, cull, t_lanes);
      ASSERT_EQ(entered, lanes) << "trial " << trial;
      for (uint32_t c = 0; c < kWideNodeWidth; ++c) {
        if ((entered >> c) & 1u) {
          ASSERT_EQ(std::memcmp(&t_entry[c], &t_lanes[c], sizeof(float)), 0) << "trial " << trial;
        }
      }
      for (uint32_t c = 0; c < kWideNodeWidth; ++c) {
        double t0 = ray.tmin, t1 = cull, scale = std::fabs(ray.tmin) + (cull < kInfinity ? std::fabs(cull) : 0.0);
        bool outside = false;
        for (int a = 0; a < 3; ++a) {
          const double lo = decoded(a, n.lo[a][c]), hi = decoded(a, n.hi[a][c]), o = ray.org[a], d = ray.dir[a];
          if (d == 0.0) {
            outside = outside || o < lo || o > hi;
            continue;
          }
          double tn = (lo - o) / d, tf = (hi - o) / d;
          if (tn > tf) std::swap(tn, tf);
          t0 = std::max(t0, tn);
          t1 = std::min(t1, tf);
          scale = std::max({scale, std::fabs(tn), std::fabs(tf)});
        }
        // Clearly through the box (by more than double's rounding): the test must enter it.
        if (outside || !(t1 - t0 > 0x1.0p-40 * scale)) continue;
        ++checked;
        narrow += t1 - t0 < 0x1.0p-16 * scale;
        ASSERT_TRUE((entered >> c) & 1u) << "trial " << trial << " child " << c << ": passes through [" << t0 << ", "
                                         << t1 << "]";
        // No later: exactly so for the folded constants; within rounding (a few float ulps, which
        // the cull slack covers) for the decoded boxes' test, which a ray parallel to some planes
        // takes in both.
        const bool decoded = !folded || ray.dir[0] == 0.0f || ray.dir[1] == 0.0f || ray.dir[2] == 0.0f;
        ASSERT_LE(double(t_entry[c]), t0 + (decoded ? 0x1.0p-21 : 0x1.0p-40) * scale)
            << std::hexfloat << (folded ? "folded" : "decoded") << " trial " << trial << " child " << c
            << ": enters at " << t_entry[c] << ", exactly " << t0;
      }
    }
  }
  EXPECT_GT(checked, 20000u);
  EXPECT_GT(narrow, 200u) << "the rays should graze many boxes";
}

// The ray loops built for each instruction set (runtime-cpu/src/trace_batch.h: SSE2, and AVX2
// where this processor has it, whose wide-node box test takes eight children a step and whose
// quad test eight quads) return the same hits, byte for byte, for every layout and ray kind,
// closest and any hit. Fandisk's sharp edges and the feature rays aimed at vertices and edges
// send rays onto edges, where a lane's edge function is exactly zero and the scalar test takes
// over.
TEST(CpuInstructionSets, SameHitsOnEveryLayout) {
  cpu::InstructionSet sets[2];
  const int n = cpu::available_instruction_sets(sets);
  ASSERT_GE(n, 1);
  ASSERT_STREQ(sets[0].name, "sse2");
  if (n < 2) GTEST_SKIP() << "this processor runs only the baseline loop: nothing to compare";
  for (const char* name : {"armadillo.off", "fandisk.off"}) {
    for (const compiler::Mode mode : {compiler::Mode::Watertight, compiler::Mode::Paper, compiler::Mode::Float})
      for (const compiler::NodeLayout nodes : {compiler::NodeLayout::Wide, compiler::NodeLayout::Pairs})
       for (const compiler::LeafLayout leaves : {compiler::LeafLayout::Quads, compiler::LeafLayout::Clusters}) {
        if (nodes == compiler::NodeLayout::Wide && mode != compiler::Mode::Watertight) continue;
        if (leaves == compiler::LeafLayout::Clusters && nodes != compiler::NodeLayout::Wide) continue;
        compiler::CompileOptions o;
        o.mode = mode;
        o.nodes = nodes;
        o.leaves = leaves;
        const std::vector<uint8_t> bytes = compiler::compile_mesh(compiler::import_mesh(cgal_mesh(name)), o, nullptr);
        const Scene scene = Scene::from_bytes(bytes.data(), bytes.size(), name);
        const FileHeader& h = scene.header();
        std::vector<Ray> rays = tools::camera_rays(tools::auto_camera(h.scene_min, h.scene_max), 96, 64);
        for (const std::vector<Ray>& more :
             {tools::diffuse_rays(scene, 96, 64, 20000, 3), tools::shadow_rays(scene, 96, 64, 20000, 4),
              tools::feature_rays(scene, 20000, 5)})
          rays.insert(rays.end(), more.begin(), more.end());
        for (const bool any_hit : {false, true}) {
          std::vector<Hit> base(rays.size()), other(rays.size());
          sets[0].trace(scene.view(), rays.data(), base.data(), 0, rays.size(), any_hit);
          sets[1].trace(scene.view(), rays.data(), other.data(), 0, rays.size(), any_hit);
          uint64_t hits = 0;
          for (size_t i = 0; i < rays.size(); ++i) {
            hits += base[i].prim != kInvalidId;
            ASSERT_TRUE(same_bits(base[i], other[i])) << name << ": " << sets[1].name << " against sse2, ray " << i << ": t=" << other[i].t
                                                      << " id=" << other[i].prim << ", sse2 t=" << base[i].t << " id=" << base[i].prim;
          }
          EXPECT_GT(hits, rays.size() / 2);
        }
      }
  }
}

compiler::SourceMesh two_triangles() {
  compiler::SourceMesh m;
  m.positions = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}};
  m.triangles = {{0, 1, 2}, {0, 2, 3}};
  m.triangle_material = {0, 0};
  return m;
}

TEST(Traversal, OneLeafSceneHasAnEmptySiblingAndTraces) {
  const std::vector<uint8_t> bytes = compile_bytes(two_triangles(), compiler::Mode::Paper);
  const Scene scene = Scene::from_bytes(bytes.data(), bytes.size(), "quad");
  EXPECT_EQ(scene.header().leaf_count, 1u);
  EXPECT_EQ(scene.view().pairs_q16[0].info[1], kEmptyNode);
  const Ray down{{0.25f, 0.75f, 1.0f}, 0.0f, {0.0f, 0.0f, -1.0f}, kInfinity};
  const Hit hit = scene.intersect(down);
  EXPECT_EQ(hit.t, 1.0f);
  EXPECT_NE(hit.prim, kInvalidId);
}

TEST(Traversal, DegenerateRaysAreDefinedMisses) {
  const std::vector<uint8_t> bytes = compile_bytes(two_triangles(), compiler::Mode::Float);
  const Scene scene = Scene::from_bytes(bytes.data(), bytes.size(), "quad");
  const float nan = std::nanf("");
  const Ray good{{0.25f, 0.75f, 1.0f}, 0.0f, {0.0f, 0.0f, -1.0f}, kInfinity};
  ASSERT_NE(scene.intersect(good).prim, kInvalidId);
  for (int field = 0; field < 8; ++field) {
    Ray r = good;
    reinterpret_cast<float*>(&r)[field] = nan;
    const Hit h = scene.intersect(r);
    EXPECT_EQ(h.prim, kInvalidId) << "NaN in field " << field;
    EXPECT_TRUE(std::isinf(h.t));
  }
  Ray zero = good;
  zero.dir[2] = 0.0f;
  EXPECT_EQ(scene.intersect(zero).prim, kInvalidId);
  Ray inverted = good;
  inverted.tmin = 2.0f;
  inverted.tmax = 1.0f;
  EXPECT_EQ(scene.intersect(inverted).prim, kInvalidId);
  Ray short_ray = good;
  short_ray.tmax = 0.5f;
  EXPECT_EQ(scene.intersect(short_ray).prim, kInvalidId);
  Ray exact = good;  // tmin = tmax = the hit distance still hits
  exact.tmin = exact.tmax = 1.0f;
  EXPECT_EQ(scene.intersect(exact).t, 1.0f);
}

TEST(Traversal, SharedEdgeOfAQuadIsNotMissedAndTiesGoToTheSmallerId) {
  const std::vector<uint8_t> bytes = compile_bytes(two_triangles(), compiler::Mode::Float);
  const Scene scene = Scene::from_bytes(bytes.data(), bytes.size(), "quad");
  // Down the shared diagonal of the two triangles, axis-parallel with -0 components.
  for (float s : {0.125f, 0.5f, 0.75f}) {
    const Ray r{{s, s, 1.0f}, 0.0f, {-0.0f, 0.0f, -1.0f}, kInfinity};
    const Hit h = scene.intersect(r);
    ASSERT_NE(h.prim, kInvalidId) << "ray through the diagonal at " << s;
    EXPECT_EQ(h.t, 1.0f);
    EXPECT_EQ(h.prim, 0u) << "both triangles are hit at the same t: the smaller id wins";
  }
}

TEST(Traversal, ThreadCountDoesNotChangeHits) {
  const compiler::SourceMesh mesh = compiler::import_mesh(cgal_mesh("bunny00.off"));
  const std::vector<uint8_t> bytes = compile_bytes(mesh, compiler::Mode::Paper);
  const Scene scene = Scene::from_bytes(bytes.data(), bytes.size(), "bunny");
  const std::vector<Ray> rays = tools::random_rays(scene.header().scene_min, scene.header().scene_max, 50000, 11);
  std::vector<Hit> one(rays.size()), two(rays.size());
  scene.trace(rays.data(), one.data(), rays.size(), false, 1);
  scene.trace(rays.data(), two.data(), rays.size(), false, 2);
  EXPECT_EQ(std::memcmp(one.data(), two.data(), one.size() * sizeof(Hit)), 0);
}

// The CPU tests a leaf's quads several at a time (quad_lanes.h: four in this baseline build;
// the AVX2 loop's eight meet the same rays in CpuInstructionSets.SameHitsOnEveryLayout); each
// lane must give what the scalar test of one quad gives. On fandisk (sharp edges) in paper and watertight mode, whole leaves
// are tested both ways for rays aimed at decoded vertices and edge midpoints, axis-parallel
// ones among them (their vertices shear to exact zeros, so edge functions are exactly 0 and the
// double-precision decision runs), with the ray's own tmax and with tmax at the hit itself (a
// tie), for closest and any hit: the same hit to the bit, and the same stop.
TEST(QuadLanes, FourAtATimeEqualsOneByOne) {
  const compiler::SourceMesh mesh = compiler::import_mesh(cgal_mesh("fandisk.off"));
  for (const compiler::Mode mode : {compiler::Mode::Paper, compiler::Mode::Watertight}) {
    const std::vector<uint8_t> bytes = compile_bytes(mesh, mode);
    const Scene scene = Scene::from_bytes(bytes.data(), bytes.size(), "fandisk");
    const SceneView& s = scene.view();
    ASSERT_FALSE(s.framed) << "the axis-parallel rays below are made in the file's local space";
    std::vector<Ray> rays = tools::feature_rays(scene, 4000, 5);
    SplitMix64 rng{9};
    for (int i = 0; i < 4000; ++i) {  // axis-parallel, through a vertex or an edge midpoint
      const Triangle t = scene.triangle(uint32_t(rng.next() % scene.id_count()) & ~1u);
      const uint64_t pick = rng.next() % 6;
      Ray ray{};
      for (int a = 0; a < 3; ++a)
        ray.org[a] = pick < 3 ? t.p[pick][a] : 0.5f * t.p[pick - 3][a] + 0.5f * t.p[(pick - 2) % 3][a];
      const int axis = int(rng.next() % 3);
      const float side = rng.next() % 2 ? 1.0f : -1.0f;
      ray.org[axis] += side * 2.0f;
      ray.dir[axis] = -side;
      ray.tmax = kInfinity;
      rays.push_back(ray);
    }
    uint64_t compared = 0, hits = 0, on_edge = 0;
    with_layout(s, [&](auto layout) {
      using Layout = decltype(layout);
      for (const Ray& world : rays) {
        const Ray ray = ray_to_local(s, world);
        RayPrecomp r;
        if (!prepare_ray(ray, &r)) continue;
        const Hit reference = brute_force(scene, world);
        // The leaf of the hit, and one at random.
        const uint32_t leaves[2] = {reference.prim != kInvalidId ? scene.leaf_of(reference.prim / 2) : 0u,
                                    uint32_t(rng.next() % s.leaf_count)};
        for (const uint32_t leaf : leaves)
          for (const bool any_hit : {false, true})
            for (const bool at_hit : {false, true}) {
              const typename Layout::LeafState l = Layout::open_leaf(s, leaf);
              HitRecorder lanes = HitRecorder::start(ray, any_hit);
              if (at_hit && reference.prim != kInvalidId) lanes.tmax = reference.t;
              HitRecorder one = lanes;
              const bool lanes_stop = Layout::intersect_primitives(s, l, l.begin, l.end, r, lanes);
              bool one_stop = false;
              for (uint32_t q = l.begin; q < l.end && !one_stop; ++q)
                one_stop = Layout::intersect_primitive(s, l, q, r, one);
              ++compared;
              ASSERT_EQ(lanes_stop, one_stop) << "leaf " << leaf;
              ASSERT_TRUE(same_bits(lanes.best, one.best))
                  << "leaf " << leaf << ": lanes t=" << lanes.best.t << " id=" << lanes.best.prim
                  << ", one by one t=" << one.best.t << " id=" << one.best.prim;
              hits += one.best.prim != kInvalidId;
              // A barycentric exactly 0 is an edge function exactly 0: the scalar decision.
              on_edge += one.best.prim != kInvalidId && (one.best.u == 0.0f || one.best.v == 0.0f);
            }
      }
    });
    EXPECT_GT(compared, 30000u);
    EXPECT_GT(hits, compared / 8);
    EXPECT_GT(on_edge, 1000u) << "the axis-parallel rays should reach the double-precision decision";
  }
}

// The "separated" rule of spec 8.3 drops a triangle only when the ray's line misses it: on
// random sheared triangles around the ray (coordinates exact zeros, small integers or random
// floats, so that edges and vertices through the ray are common), a triangle it drops must have
// the ray strictly outside, by the exact orientation of the float values (products of two
// floats are exact in double, and the sign of a difference of doubles is exact), or be
// degenerate (all three orientations zero, no hit either way).
TEST(TriangleTest, SeparatedDropsOnlyTrianglesTheRayMisses) {
  std::mt19937 rng(11);
  std::uniform_int_distribution<int> kind(0, 2), small(-2, 2);
  std::uniform_real_distribution<float> any(-1.0f, 1.0f);
  auto coordinate = [&] {
    switch (kind(rng)) {
      case 0: return 0.0f;
      case 1: return float(small(rng));
      default: return any(rng);
    }
  };
  auto orientation = [](const ShearedVertex& p, const ShearedVertex& q) {
    const double d = double(p.x) * double(q.y) - double(p.y) * double(q.x);
    return (d > 0.0) - (d < 0.0);
  };
  uint64_t dropped = 0, kept = 0;
  for (int n = 0; n < 200000; ++n) {
    const ShearedVertex a{coordinate(), coordinate(), 1.0f}, b{coordinate(), coordinate(), 1.0f},
        c{coordinate(), coordinate(), 1.0f};
    if (!separated(a, b, c)) {
      ++kept;
      continue;
    }
    ++dropped;
    const int u = orientation(c, b), v = orientation(a, c), w = orientation(b, a);
    const bool degenerate = u == 0 && v == 0 && w == 0;
    const bool outside = (u < 0 || v < 0 || w < 0) && (u > 0 || v > 0 || w > 0);
    ASSERT_TRUE(outside || degenerate) << "dropped a triangle holding the ray: (" << a.x << "," << a.y << ") ("
                                       << b.x << "," << b.y << ") (" << c.x << "," << c.y << ")";
  }
  EXPECT_GT(dropped, 10000u);
  EXPECT_GT(kept, 10000u);
}

}  // namespace
}  // namespace qbvh16::test
