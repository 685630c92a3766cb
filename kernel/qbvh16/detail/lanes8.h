// lanes8.h - eight binary32 lanes (AVX2) for the CPU runtime: a wide node's eight child boxes
// in one step.
//
// As lanes4.h: every operation is the IEEE operation of each lane, so code written once over a
// float type F gives in each lane the bits that F = float gives (abs_float's -0 aside, as
// there). Only where the compiler targets AVX2; no fused multiply-add is formed (the build's
// -ffp-contract=off, and no FMA intrinsic here).
#pragma once

#if defined(__AVX2__)

#include <cstdint>
#include <cstring>

#include <immintrin.h>

namespace qbvh16 {

struct Mask8 {
  __m256 m;
  int bits() const { return _mm256_movemask_ps(m); }  // lane i -> bit i
};

struct Lanes8 {
  __m256 v;
  Lanes8() = default;
  explicit Lanes8(float x) : v(_mm256_set1_ps(x)) {}
  explicit Lanes8(__m256 x) : v(x) {}
  // Eight 8-bit unsigned values (a wide node's child coordinates), converted exactly.
  static Lanes8 from_u8(const uint8_t* p) {
    int64_t word;  // one load; x86 is little-endian, so p[0] lands in lane 0
    std::memcpy(&word, p, sizeof word);
    return Lanes8(_mm256_cvtepi32_ps(_mm256_cvtepu8_epi32(_mm_cvtsi64_si128(word))));
  }
  void store(float* p) const { _mm256_storeu_ps(p, v); }
};

inline Lanes8 operator+(Lanes8 a, Lanes8 b) { return Lanes8(_mm256_add_ps(a.v, b.v)); }
inline Lanes8 operator-(Lanes8 a, Lanes8 b) { return Lanes8(_mm256_sub_ps(a.v, b.v)); }
inline Lanes8 operator*(Lanes8 a, Lanes8 b) { return Lanes8(_mm256_mul_ps(a.v, b.v)); }
// The ordered, non-signalling comparisons of C++ (false for a NaN), as SSE's cmpltps and cmpleps.
inline Mask8 operator<(Lanes8 a, Lanes8 b) { return {_mm256_cmp_ps(a.v, b.v, _CMP_LT_OQ)}; }
inline Mask8 operator>(Lanes8 a, Lanes8 b) { return {_mm256_cmp_ps(a.v, b.v, _CMP_GT_OQ)}; }
inline Mask8 operator<=(Lanes8 a, Lanes8 b) { return {_mm256_cmp_ps(a.v, b.v, _CMP_LE_OQ)}; }
inline Mask8 operator>=(Lanes8 a, Lanes8 b) { return {_mm256_cmp_ps(a.v, b.v, _CMP_GE_OQ)}; }
// minps and maxps return their second operand unless the first compares less (greater), as
// less_of and greater_of in intersect.h do.
inline Lanes8 less_of(Lanes8 a, Lanes8 b) { return Lanes8(_mm256_min_ps(a.v, b.v)); }
inline Lanes8 greater_of(Lanes8 a, Lanes8 b) { return Lanes8(_mm256_max_ps(a.v, b.v)); }
// The sign bit cleared (-0 gives +0; lanes4.h says why that does not matter).
inline Lanes8 abs_float(Lanes8 a) { return Lanes8(_mm256_andnot_ps(_mm256_set1_ps(-0.0f), a.v)); }

}  // namespace qbvh16

#endif
