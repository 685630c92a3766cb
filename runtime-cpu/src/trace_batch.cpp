// trace_batch.cpp - the ray loop of one instruction set (trace_batch.h): built with
// QBVH16_CPU_ISA=sse2 for baseline x86-64, and with QBVH16_CPU_ISA=avx2 and -mavx2.
#include "trace_batch.h"

#include "qbvh16/detail/instance_traversal.h"
#include "qbvh16/detail/traverse.h"

#if !defined(QBVH16_CPU_ISA)
#error "trace_batch.cpp is built once per instruction set, with QBVH16_CPU_ISA set"
#endif
#define QBVH16_BATCH_NAME(isa) QBVH16_BATCH_NAME_(isa)
#define QBVH16_BATCH_NAME_(isa) trace_batch_##isa
#define QBVH16_INSTANCES_BATCH_NAME(isa) QBVH16_INSTANCES_BATCH_NAME_(isa)
#define QBVH16_INSTANCES_BATCH_NAME_(isa) trace_instances_batch_##isa

namespace qbvh16::cpu {

// flatten: every function the kernel calls is inlined here, so this object holds no inline
// function of the kernel out of line. Otherwise the AVX2 build would define copies (compiled
// for AVX2) of inline functions that other objects use too, and the linker could pick one of
// them for a baseline caller, which would then fault on a processor without AVX2 (the one
// definition rule lets it). tests/check_isa_object.sh checks the object's symbols.
__attribute__((flatten)) void QBVH16_BATCH_NAME(QBVH16_CPU_ISA)(const SceneView& scene, const Ray* rays, Hit* hits,
                                                                 uint64_t begin, uint64_t end, bool any_hit) {
  for (uint64_t i = begin; i < end; ++i) hits[i] = trace(scene, rays[i], any_hit);
}

__attribute__((flatten)) void QBVH16_INSTANCES_BATCH_NAME(QBVH16_CPU_ISA)(const InstancedView& scene, const Ray* rays,
                                                                           InstanceHit* hits, uint64_t begin,
                                                                           uint64_t end, bool any_hit) {
  for (uint64_t i = begin; i < end; ++i) hits[i] = trace_instances(scene, rays[i], any_hit);
}

}  // namespace qbvh16::cpu
