// box4.h - an axis-aligned box in four float lanes (x, y, z and one unused), for the SAH
// builder's inner loops: growing a box is then two instructions rather than six comparisons.
//
// Each lane does what Aabb (aabb.h) does on its axis, to the bit: grow keeps the old bound
// unless the new one compares strictly beyond it, as std::min and std::max do (minps and
// maxps return their second operand unless the first compares less or greater, so the new
// value goes first), and the centroid is 0.5 lo + 0.5 hi rounded as there.
#pragma once

#include <cstring>
#include <limits>

#include "aabb.h"

#if defined(__SSE2__)
#include <emmintrin.h>
#endif

namespace qbvh16::compiler {

#if defined(__SSE2__)
struct Lanes3 {
  __m128 v;
  static Lanes3 load(const float* p) { return {_mm_loadu_ps(p)}; }  // p[0..3]; lane 3 is ignored
  static Lanes3 all(float x) { return {_mm_set1_ps(x)}; }
  void store(float out[4]) const { _mm_storeu_ps(out, v); }
  friend Lanes3 lower(Lanes3 current, Lanes3 candidate) { return {_mm_min_ps(candidate.v, current.v)}; }
  friend Lanes3 higher(Lanes3 current, Lanes3 candidate) { return {_mm_max_ps(candidate.v, current.v)}; }
  friend Lanes3 midpoint(Lanes3 lo, Lanes3 hi) {
    const __m128 half = _mm_set1_ps(0.5f);
    return {_mm_add_ps(_mm_mul_ps(half, lo.v), _mm_mul_ps(half, hi.v))};
  }
};
#else
struct Lanes3 {
  float v[4];
  static Lanes3 load(const float* p) {
    Lanes3 l;
    std::memcpy(l.v, p, sizeof l.v);
    return l;
  }
  static Lanes3 all(float x) { return {{x, x, x, x}}; }
  void store(float out[4]) const { std::memcpy(out, v, sizeof v); }
  friend Lanes3 lower(Lanes3 current, Lanes3 candidate) {
    for (int a = 0; a < 4; ++a) current.v[a] = std::min(current.v[a], candidate.v[a]);
    return current;
  }
  friend Lanes3 higher(Lanes3 current, Lanes3 candidate) {
    for (int a = 0; a < 4; ++a) current.v[a] = std::max(current.v[a], candidate.v[a]);
    return current;
  }
  friend Lanes3 midpoint(Lanes3 lo, Lanes3 hi) {
    for (int a = 0; a < 4; ++a) lo.v[a] = 0.5f * lo.v[a] + 0.5f * hi.v[a];
    return lo;
  }
};
#endif

struct Box4 {
  Lanes3 lo = Lanes3::all(std::numeric_limits<float>::infinity());
  Lanes3 hi = Lanes3::all(-std::numeric_limits<float>::infinity());

  void grow(const Box4& b) {
    lo = lower(lo, b.lo);
    hi = higher(hi, b.hi);
  }
  void grow(Lanes3 p) {
    lo = lower(lo, p);
    hi = higher(hi, p);
  }
  Aabb aabb() const {
    float l[4], h[4];
    lo.store(l);
    hi.store(h);
    Aabb out;
    for (int a = 0; a < 3; ++a) {
      out.lo[a] = l[a];
      out.hi[a] = h[a];
    }
    return out;
  }
  double half_area() const { return aabb().half_area(); }
};

}  // namespace qbvh16::compiler
