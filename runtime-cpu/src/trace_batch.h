// trace_batch.h - the CPU runtime's ray loop, built once per instruction set.
//
// trace_batch.cpp is compiled twice: for baseline x86-64 (SSE2) and, where the compiler can
// target it, for AVX2 (a wide node's eight child boxes in one step, lanes8.h, and three-operand
// encodings). Scene::trace calls the one this processor runs. Every lane computes the IEEE
// operations of the scalar code (no fused multiply-add on either), so both give the same hits.
#pragma once

#include <cstdint>

#include "qbvh16/detail/scene_view.h"
#include "qbvh16/ray.h"

namespace qbvh16::cpu {

// Closest hits (any_hit = false) or first hits of rays [begin, end) into hits[begin, end).
using TraceBatch = void (*)(const SceneView& scene, const Ray* rays, Hit* hits, uint64_t begin, uint64_t end,
                            bool any_hit);

// The same for an instanced scene (format 1.5): the two-level traversal.
using TraceInstancesBatch = void (*)(const InstancedView& scene, const Ray* rays, InstanceHit* hits, uint64_t begin,
                                     uint64_t end, bool any_hit);

void trace_batch_sse2(const SceneView& scene, const Ray* rays, Hit* hits, uint64_t begin, uint64_t end, bool any_hit);
void trace_instances_batch_sse2(const InstancedView& scene, const Ray* rays, InstanceHit* hits, uint64_t begin,
                                uint64_t end, bool any_hit);
#if defined(QBVH16_HAVE_AVX2_BATCH)
void trace_batch_avx2(const SceneView& scene, const Ray* rays, Hit* hits, uint64_t begin, uint64_t end, bool any_hit);
void trace_instances_batch_avx2(const InstancedView& scene, const Ray* rays, InstanceHit* hits, uint64_t begin,
                                uint64_t end, bool any_hit);
#endif

struct InstructionSet {
  const char* name;  // "sse2", "avx2"
  TraceBatch trace;
  TraceInstancesBatch trace_instances;
};

// The instruction sets built into this runtime that this processor runs, baseline first.
int available_instruction_sets(InstructionSet out[2]);

// The one Scene::trace uses: the last of available_instruction_sets(), or the one the
// environment variable QBVH16_CPU_ISA names if it is available (for comparisons and tests).
InstructionSet chosen_instruction_set();

}  // namespace qbvh16::cpu
