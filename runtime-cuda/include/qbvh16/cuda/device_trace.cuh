// device_trace.cuh - the traversal as a __device__ function, for an app's own kernels.
//
// qbvh16::trace(view, ray, any_hit) is the very function the CPU runtime calls: decode, slab
// test and watertight triangle test are compiled from the same headers for both, which is why
// the hits agree to the bit. Compile the kernel with -fmad=false and without --use_fast_math
// (the qbvh16::runtime_cuda target carries these flags): a fused multiply-add rounds
// differently from the CPU's separate multiply and add.
//
// An instanced scene (format 1.5): qbvh16::trace_instances(device_scene.instanced_view(), ray,
// any_hit), the CPU runtime's two-level traversal, returns an InstanceHit. (Its view() throws;
// qbvh16::trace given an instanced view anyway answers with a miss.)
#pragma once

#include "qbvh16/detail/instance_traversal.h"
#include "qbvh16/detail/traverse.h"
