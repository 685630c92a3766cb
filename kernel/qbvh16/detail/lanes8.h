// lanes8.h - eight binary32 lanes (AVX2) for the CPU runtime: a wide node's eight child boxes
// in one step, eight quads' corners.
//
// As lanes4.h: every operation is the IEEE operation of each lane, so code written once over a
// float type F gives in each lane the bits that F = float gives (abs_float's -0 aside, as
// there). Only where the compiler targets AVX2; no fused multiply-add is formed (the build's
// -ffp-contract=off, and no FMA intrinsic here).
#pragma once

#if defined(__AVX2__)

#include <cstdint>

#include <immintrin.h>

namespace qbvh16 {

struct Mask8 {
  __m256 m;
  int bits() const { return _mm256_movemask_ps(m); }  // lane i -> bit i
};

struct Lanes8 {
  static constexpr int kLanes = 8;
  __m256 v;
  Lanes8() = default;
  explicit Lanes8(float x) : v(_mm256_set1_ps(x)) {}
  explicit Lanes8(__m256 x) : v(x) {}
  // The eight 8-bit unsigned values of `word` (a wide node's child coordinates; byte j, the
  // lowest first, in lane j), converted exactly.
  static Lanes8 from_u8(uint64_t word) {
    return Lanes8(_mm256_cvtepi32_ps(_mm256_cvtepu8_epi32(_mm_cvtsi64_si128(int64_t(word)))));
  }
  // Eight signed 16-bit values (vertex offsets), converted exactly.
  static Lanes8 from_i16(__m128i q) { return Lanes8(_mm256_cvtepi32_ps(_mm256_cvtepi16_epi32(q))); }
  // float(base + q * 2^shift) of the same eight values, as Lanes4::from_lattice_i16.
  static Lanes8 from_lattice_i16(__m128i q, int32_t base, uint32_t shift) {
    const __m256i n = _mm256_sll_epi32(_mm256_cvtepi16_epi32(q), _mm_cvtsi32_si128(int(shift)));
    return Lanes8(_mm256_cvtepi32_ps(_mm256_add_epi32(n, _mm256_set1_epi32(base))));
  }
  // Eight 32-bit integers (lattice coordinates, at most 2^24: exact).
  static Lanes8 from_i32(const int32_t* p) {
    return Lanes8(_mm256_cvtepi32_ps(_mm256_loadu_si256(reinterpret_cast<const __m256i*>(p))));
  }
  void store(float* p) const { _mm256_storeu_ps(p, v); }
  static Lanes8 load(const float* p) { return Lanes8(_mm256_loadu_ps(p)); }
};

inline Mask8 operator&(Mask8 a, Mask8 b) { return {_mm256_and_ps(a.m, b.m)}; }
inline Mask8 operator|(Mask8 a, Mask8 b) { return {_mm256_or_ps(a.m, b.m)}; }

inline Lanes8 operator+(Lanes8 a, Lanes8 b) { return Lanes8(_mm256_add_ps(a.v, b.v)); }
inline Lanes8 operator-(Lanes8 a, Lanes8 b) { return Lanes8(_mm256_sub_ps(a.v, b.v)); }
inline Lanes8 operator*(Lanes8 a, Lanes8 b) { return Lanes8(_mm256_mul_ps(a.v, b.v)); }
// The ordered, non-signalling comparisons of C++ (false for a NaN), as SSE's cmpltps and cmpleps.
inline Mask8 operator<(Lanes8 a, Lanes8 b) { return {_mm256_cmp_ps(a.v, b.v, _CMP_LT_OQ)}; }
inline Mask8 operator>(Lanes8 a, Lanes8 b) { return {_mm256_cmp_ps(a.v, b.v, _CMP_GT_OQ)}; }
inline Mask8 operator<=(Lanes8 a, Lanes8 b) { return {_mm256_cmp_ps(a.v, b.v, _CMP_LE_OQ)}; }
inline Mask8 operator>=(Lanes8 a, Lanes8 b) { return {_mm256_cmp_ps(a.v, b.v, _CMP_GE_OQ)}; }
inline Mask8 operator==(Lanes8 a, Lanes8 b) { return {_mm256_cmp_ps(a.v, b.v, _CMP_EQ_OQ)}; }
inline Lanes8 operator/(Lanes8 a, Lanes8 b) { return Lanes8(_mm256_div_ps(a.v, b.v)); }  // IEEE, as float's
// minps and maxps return their second operand unless the first compares less (greater), as
// less_of and greater_of in intersect.h do.
inline Lanes8 less_of(Lanes8 a, Lanes8 b) { return Lanes8(_mm256_min_ps(a.v, b.v)); }
inline Lanes8 greater_of(Lanes8 a, Lanes8 b) { return Lanes8(_mm256_max_ps(a.v, b.v)); }
// The sign bit cleared (-0 gives +0; lanes4.h says why that does not matter).
inline Lanes8 abs_float(Lanes8 a) { return Lanes8(_mm256_andnot_ps(_mm256_set1_ps(-0.0f), a.v)); }

// The twelve columns of eight rows of twelve 16-bit values (eight quads: column 3k + a is
// corner k's coordinate a, as lanes4.h's I16Columns4), transposed once: each row is read in two
// loads (its first eight values, then its last four), and three rounds of interleaving turn
// rows into columns. Only the rows' own 24 bytes are read.
struct I16Columns8 {
  __m128i column[12];  // eight 16-bit values: row j in element j
  Lanes8 as_float(int c) const { return Lanes8::from_i16(column[c]); }
  Lanes8 on_lattice(int c, int32_t base, uint32_t shift) const {
    return Lanes8::from_lattice_i16(column[c], base, shift);
  }
};

inline I16Columns8 load_columns(const int16_t* const row[8], Lanes8) {
  __m128i first[8], last[8];
  for (int j = 0; j < 8; ++j) {
    first[j] = _mm_loadu_si128(reinterpret_cast<const __m128i*>(row[j]));     // values 0..7
    last[j] = _mm_loadl_epi64(reinterpret_cast<const __m128i*>(row[j] + 8));  // values 8..11
  }
  I16Columns8 out;
  // Values 0..7: pairs of rows interleaved by 16 bits, then by 32, then by 64.
  __m128i a[8], b[8];
  for (int j = 0; j < 4; ++j) {
    a[2 * j] = _mm_unpacklo_epi16(first[2 * j], first[2 * j + 1]);      // values 0..3 of rows 2j, 2j+1
    a[2 * j + 1] = _mm_unpackhi_epi16(first[2 * j], first[2 * j + 1]);  // values 4..7
  }
  for (int h = 0; h < 2; ++h)      // rows 0..3, rows 4..7
    for (int g = 0; g < 2; ++g) {  // values 0..3, values 4..7
      const __m128i x = a[4 * h + g], y = a[4 * h + 2 + g];
      b[4 * h + 2 * g] = _mm_unpacklo_epi32(x, y);      // values 4g, 4g+1 of four rows
      b[4 * h + 2 * g + 1] = _mm_unpackhi_epi32(x, y);  // values 4g+2, 4g+3
    }
  for (int k = 0; k < 4; ++k) {  // b[k]: rows 0..3 of values 2k, 2k+1; b[4 + k]: rows 4..7
    out.column[2 * k] = _mm_unpacklo_epi64(b[k], b[4 + k]);
    out.column[2 * k + 1] = _mm_unpackhi_epi64(b[k], b[4 + k]);
  }
  // Values 8..11 the same way, from the half-filled loads.
  __m128i c[4], d[4];
  for (int j = 0; j < 4; ++j) c[j] = _mm_unpacklo_epi16(last[2 * j], last[2 * j + 1]);  // values 8..11 of rows 2j, 2j+1
  for (int h = 0; h < 2; ++h) {
    d[2 * h] = _mm_unpacklo_epi32(c[2 * h], c[2 * h + 1]);      // values 8, 9 of rows 4h..4h+3
    d[2 * h + 1] = _mm_unpackhi_epi32(c[2 * h], c[2 * h + 1]);  // values 10, 11
  }
  for (int k = 0; k < 2; ++k) {
    out.column[8 + 2 * k] = _mm_unpacklo_epi64(d[k], d[2 + k]);
    out.column[9 + 2 * k] = _mm_unpackhi_epi64(d[k], d[2 + k]);
  }
  return out;
}

}  // namespace qbvh16

#endif
