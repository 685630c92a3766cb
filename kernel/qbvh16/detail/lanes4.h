// lanes4.h - four binary32 lanes for the CPU runtime: a node's child boxes, a quad's corners,
// four quads' corners (with SSE2; lanes8.h gives eight with AVX2).
//
// Every operation is the IEEE operation of each lane (SSE2 on x86-64, a plain loop elsewhere),
// so code written once over a float type F gives, in each lane, the bits that F = float gives
// (abs_float's -0 aside, see there). The comparisons are the ordered ones of C++ (false for a
// NaN), as the scalar code expects; their masks read out as bits. CPU only: the GPU tests one
// box per thread.
#pragma once

#include <cstdint>

#if defined(__SSE2__)
#include <emmintrin.h>
#endif

namespace qbvh16 {

#if defined(__SSE2__)

struct Mask4 {
  __m128 m;
  int bits() const { return _mm_movemask_ps(m); }  // lane i -> bit i
};

struct Lanes4 {
  static constexpr int kLanes = 4;
  __m128 v;
  Lanes4() = default;
  explicit Lanes4(float x) : v(_mm_set1_ps(x)) {}
  explicit Lanes4(__m128 x) : v(x) {}
  static Lanes4 pair(float a, float b) { return Lanes4(_mm_setr_ps(a, b, a, b)); }  // a pair's two boxes
  // The four 8-bit unsigned values of `word` (a wide node's child coordinates; byte j, the
  // lowest first, in lane j), converted exactly.
  static Lanes4 from_u8(uint32_t word) {
    const __m128i zero = _mm_setzero_si128();
    const __m128i bytes = _mm_cvtsi32_si128(int(word));
    return Lanes4(_mm_cvtepi32_ps(_mm_unpacklo_epi16(_mm_unpacklo_epi8(bytes, zero), zero)));
  }
  // *p[0], ..., *p[3]: 16-bit vertex offsets (one coordinate of a quad's four corners, or of
  // one corner of four quads), exactly.
  static Lanes4 from_i16(const int16_t* const p[4]) {
    return Lanes4(_mm_cvtepi32_ps(_mm_setr_epi32(*p[0], *p[1], *p[2], *p[3])));
  }
  // float(base + q * 2^shift) of the same four values: watertight lattice coordinates (decode.h,
  // decode_lattice_coordinate; the file check keeps them in int32 and exact in float). The
  // shift gives the product's bits, as two's complement multiplication does.
  static Lanes4 from_lattice_i16(const int16_t* const p[4], int32_t base, uint32_t shift) {
    const __m128i q = _mm_sll_epi32(_mm_setr_epi32(*p[0], *p[1], *p[2], *p[3]), _mm_cvtsi32_si128(int(shift)));
    return Lanes4(_mm_cvtepi32_ps(_mm_add_epi32(q, _mm_set1_epi32(base))));
  }
  // Four 32-bit integers (lattice coordinates, at most 2^24: exact).
  static Lanes4 from_i32(const int32_t* p) {
    return Lanes4(_mm_cvtepi32_ps(_mm_loadu_si128(reinterpret_cast<const __m128i*>(p))));
  }
  void store(float* p) const { _mm_storeu_ps(p, v); }
  static Lanes4 load(const float* p) { return Lanes4(_mm_loadu_ps(p)); }
};

inline Mask4 operator&(Mask4 a, Mask4 b) { return {_mm_and_ps(a.m, b.m)}; }
inline Mask4 operator|(Mask4 a, Mask4 b) { return {_mm_or_ps(a.m, b.m)}; }

inline Lanes4 operator+(Lanes4 a, Lanes4 b) { return Lanes4(_mm_add_ps(a.v, b.v)); }
inline Lanes4 operator-(Lanes4 a, Lanes4 b) { return Lanes4(_mm_sub_ps(a.v, b.v)); }
inline Lanes4 operator*(Lanes4 a, Lanes4 b) { return Lanes4(_mm_mul_ps(a.v, b.v)); }
inline Mask4 operator<(Lanes4 a, Lanes4 b) { return {_mm_cmplt_ps(a.v, b.v)}; }
inline Mask4 operator>(Lanes4 a, Lanes4 b) { return {_mm_cmpgt_ps(a.v, b.v)}; }
inline Mask4 operator<=(Lanes4 a, Lanes4 b) { return {_mm_cmple_ps(a.v, b.v)}; }
inline Mask4 operator>=(Lanes4 a, Lanes4 b) { return {_mm_cmpge_ps(a.v, b.v)}; }
inline Mask4 operator==(Lanes4 a, Lanes4 b) { return {_mm_cmpeq_ps(a.v, b.v)}; }
inline Lanes4 operator/(Lanes4 a, Lanes4 b) { return Lanes4(_mm_div_ps(a.v, b.v)); }  // IEEE, as float's
// minps and maxps return their second operand unless the first compares less (greater), as
// less_of and greater_of in intersect.h do.
inline Lanes4 less_of(Lanes4 a, Lanes4 b) { return Lanes4(_mm_min_ps(a.v, b.v)); }
inline Lanes4 greater_of(Lanes4 a, Lanes4 b) { return Lanes4(_mm_max_ps(a.v, b.v)); }
// The sign bit cleared. The one value where this differs from the scalar abs_float() is -0
// (here +0): the slab test then computes a far distance of +0 where the scalar one has -0,
// which no comparison tells apart, and far distances are only compared.
inline Lanes4 abs_float(Lanes4 a) { return Lanes4(_mm_andnot_ps(_mm_set1_ps(-0.0f), a.v)); }

#else  // portable fallback: the same operations, lane by lane

struct Mask4 {
  bool m[4];
  int bits() const { return int(m[0]) | int(m[1]) << 1 | int(m[2]) << 2 | int(m[3]) << 3; }
};

struct Lanes4 {
  static constexpr int kLanes = 4;
  float v[4];
  Lanes4() = default;
  explicit Lanes4(float x) : v{x, x, x, x} {}
  static Lanes4 pair(float a, float b) { return Lanes4{{a, b, a, b}}; }
  static Lanes4 from_u8(uint32_t word) {
    Lanes4 r;
    for (int i = 0; i < 4; ++i) r.v[i] = float((word >> (8 * i)) & 0xFFu);
    return r;
  }
  static Lanes4 from_i16(const int16_t* const p[4]) { return Lanes4{{float(*p[0]), float(*p[1]), float(*p[2]), float(*p[3])}}; }
  static Lanes4 from_lattice_i16(const int16_t* const p[4], int32_t base, uint32_t shift) {
    Lanes4 r;
    for (int i = 0; i < 4; ++i) r.v[i] = float(base + int32_t(*p[i]) * (int32_t(1) << shift));
    return r;
  }
  static Lanes4 from_i32(const int32_t* p) { return Lanes4{{float(p[0]), float(p[1]), float(p[2]), float(p[3])}}; }
  void store(float* p) const { for (int i = 0; i < 4; ++i) p[i] = v[i]; }
  static Lanes4 load(const float* p) { return Lanes4{{p[0], p[1], p[2], p[3]}}; }
};

#define QBVH16_LANES4_OP(op)                                          \
  inline Lanes4 operator op(Lanes4 a, Lanes4 b) {                     \
    Lanes4 r;                                                         \
    for (int i = 0; i < 4; ++i) r.v[i] = a.v[i] op b.v[i];            \
    return r;                                                         \
  }
QBVH16_LANES4_OP(+)
QBVH16_LANES4_OP(-)
QBVH16_LANES4_OP(*)
QBVH16_LANES4_OP(/)
#undef QBVH16_LANES4_OP
#define QBVH16_LANES4_CMP(op)                                         \
  inline Mask4 operator op(Lanes4 a, Lanes4 b) {                      \
    Mask4 r;                                                          \
    for (int i = 0; i < 4; ++i) r.m[i] = a.v[i] op b.v[i];            \
    return r;                                                         \
  }
QBVH16_LANES4_CMP(<)
QBVH16_LANES4_CMP(>)
QBVH16_LANES4_CMP(<=)
QBVH16_LANES4_CMP(>=)
QBVH16_LANES4_CMP(==)
#undef QBVH16_LANES4_CMP
inline Mask4 operator&(Mask4 a, Mask4 b) {
  for (int i = 0; i < 4; ++i) a.m[i] = a.m[i] && b.m[i];
  return a;
}
inline Mask4 operator|(Mask4 a, Mask4 b) {
  for (int i = 0; i < 4; ++i) a.m[i] = a.m[i] || b.m[i];
  return a;
}
inline Lanes4 operator-(Lanes4 a) {
  for (float& x : a.v) x = -x;
  return a;
}
inline Lanes4 pick(Mask4 c, Lanes4 a, Lanes4 b) {
  for (int i = 0; i < 4; ++i) a.v[i] = c.m[i] ? a.v[i] : b.v[i];
  return a;
}
inline Lanes4 less_of(Lanes4 a, Lanes4 b) { return pick(a < b, a, b); }
inline Lanes4 greater_of(Lanes4 a, Lanes4 b) { return pick(a > b, a, b); }
inline Lanes4 abs_float(Lanes4 a) { return pick(a < Lanes4(0.0f), -a, a); }

#endif

// Column c (0..11) of four rows of twelve 16-bit values, as Lanes4: the rows are quads
// (QuadQ16: corner k's coordinate a is column 3k + a), so a column is one coordinate of one
// corner of four quads. Lanes8's I16Columns8 reads eight rows the same way.
struct I16Columns4 {
  const int16_t* row[4];
  Lanes4 as_float(int c) const {
    const int16_t* const at[4] = {row[0] + c, row[1] + c, row[2] + c, row[3] + c};
    return Lanes4::from_i16(at);
  }
  Lanes4 on_lattice(int c, int32_t base, uint32_t shift) const {
    const int16_t* const at[4] = {row[0] + c, row[1] + c, row[2] + c, row[3] + c};
    return Lanes4::from_lattice_i16(at, base, shift);
  }
};
inline I16Columns4 load_columns(const int16_t* const row[4], Lanes4) { return {{row[0], row[1], row[2], row[3]}}; }

}  // namespace qbvh16
