// cluster_lanes8.h - the corners of eight quads of one cluster (format 1.4) decoded at once with
// AVX2, for the CPU's lane test of a leaf's quads (layouts.h, ClusterLayout).
//
// Each lane computes the integers decode.h computes for its quad, by the same rule: the 57 bits
// from a field's first byte, shifted down by its offset in that byte (cluster_window), masked;
// then base + field << shift. Integer arithmetic is exact, so the lattice points, and with them
// the decoded floats, are decode.h's to the bit; only the reads are gathered. Two registers of
// four 64-bit lanes each hold the eight quads' windows.
#pragma once

#if defined(__AVX2__)

#include <cstdint>

#include <immintrin.h>

#include "qbvh16/detail/decode.h"

namespace qbvh16 {

// The lattice points of the corners of eight quads, one quad a lane: n[k][a] is corner k's
// coordinate a; lone has bit j set where quad j is a lone triangle.
struct ClusterCorners8 {
  __m256i n[4][3];
  uint32_t lone;
};

// The low 32 bits of the four 64-bit lanes of lo, then of hi: eight 32-bit lanes.
inline __m256i low_halves(__m256i lo, __m256i hi) {
  const __m256i from_lo = _mm256_permutevar8x32_epi32(lo, _mm256_setr_epi32(0, 2, 4, 6, 0, 2, 4, 6));
  const __m256i from_hi = _mm256_permutevar8x32_epi32(hi, _mm256_setr_epi32(0, 2, 4, 6, 0, 2, 4, 6));
  return _mm256_blend_epi32(from_lo, from_hi, 0xF0);
}

// cluster_window of each lane's bit, gathered: the eight bytes from the byte holding it,
// shifted down by the bit's place in that byte.
inline __m256i gather_windows(const uint32_t* words, __m256i bit) {
  const __m256i window =
      _mm256_i64gather_epi64(reinterpret_cast<const long long*>(words), _mm256_srli_epi64(bit, 3), 1);
  return _mm256_srlv_epi64(window, _mm256_and_si256(bit, _mm256_set1_epi64x(7)));
}

inline __m256i field_mask(uint32_t width) { return _mm256_set1_epi64x(int64_t((uint64_t(1) << width) - 1)); }

// Quads local[0..8) (positions in the cluster's leaf) of cluster c, whose vertices are at most
// 57 bits (c.stride <= 57: each from one window, as cluster_lattice_point reads them). With
// `count` <= 4 only lanes 0..3 are gathered, and lanes 4..7 repeat them (the caller ignores the
// lanes past count): half the gathers for the many batches of a few quads.
inline ClusterCorners8 cluster_corners8(const ClusterDecode& c, const uint32_t local[8], int count) {
  ClusterCorners8 out;
  const __m256i quad_bits = _mm256_set1_epi64x(4 * int64_t(c.index_width));
  const __m256i index_mask = field_mask(c.index_width);
  const __m256i stride = _mm256_set1_epi64x(c.stride);
  const __m256i mask[3] = {field_mask(c.width[0]), field_mask(c.width[1]), field_mask(c.width[2])};
  const __m128i skip[3] = {_mm_cvtsi32_si128(0), _mm_cvtsi32_si128(int(c.width[0])),
                           _mm_cvtsi32_si128(int(c.width[0] + c.width[1]))};
  const __m128i shift = _mm_cvtsi32_si128(int(c.shift));
  __m256i point[2][4][3];  // half h (lanes 4h..4h+3), corner k, axis a: 64-bit lanes
  __m256i index[2][4];
  const int halves = count > 4 ? 2 : 1;
  for (int h = 0; h < halves; ++h) {
    const __m256i j = _mm256_cvtepu32_epi64(_mm_loadu_si128(reinterpret_cast<const __m128i*>(local + 4 * h)));
    const __m256i indices = gather_windows(c.indices, _mm256_mul_epu32(j, quad_bits));
    for (int k = 0; k < 4; ++k) {
      index[h][k] = _mm256_and_si256(_mm256_srl_epi64(indices, _mm_cvtsi32_si128(int(k * c.index_width))), index_mask);
      const __m256i vertex = gather_windows(c.vertices, _mm256_mul_epu32(index[h][k], stride));
      for (int a = 0; a < 3; ++a) point[h][k][a] = _mm256_and_si256(_mm256_srl_epi64(vertex, skip[a]), mask[a]);
    }
  }
  if (halves == 1)
    for (int k = 0; k < 4; ++k) {
      index[1][k] = index[0][k];
      for (int a = 0; a < 3; ++a) point[1][k][a] = point[0][k][a];
    }
  for (int k = 0; k < 4; ++k)
    for (int a = 0; a < 3; ++a) {
      const __m256i field = low_halves(point[0][k][a], point[1][k][a]);
      out.n[k][a] = _mm256_add_epi32(_mm256_sll_epi32(field, shift), _mm256_set1_epi32(int(c.base[a])));
    }
  const int lone_lo = _mm256_movemask_pd(_mm256_castsi256_pd(_mm256_cmpeq_epi64(index[0][3], index[0][2])));
  const int lone_hi = _mm256_movemask_pd(_mm256_castsi256_pd(_mm256_cmpeq_epi64(index[1][3], index[1][2])));
  out.lone = uint32_t(lone_lo | lone_hi << 4);
  return out;
}

}  // namespace qbvh16

#endif
