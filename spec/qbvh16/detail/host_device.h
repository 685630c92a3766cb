// host_device.h - marks code that compiles for both the CPU and the CUDA runtime.
//
// Decode and intersection are written once, in headers marked QBVH16_HD, and both runtimes use
// them: that is what lets them return bit-identical hits. Code under this mark uses no standard
// containers, no exceptions and no library maths whose result could differ between host and
// device; it relies on IEEE single precision with no contraction of a*b+c into an FMA
// (-ffp-contract=off on the host, -fmad=false for nvcc).
#pragma once

#if defined(__CUDACC__)
#define QBVH16_HD __host__ __device__ __forceinline__
#define QBVH16_UNROLL _Pragma("unroll")
#else
#define QBVH16_HD inline
#define QBVH16_UNROLL
#endif
