// splitmix64.h - the project's deterministic random numbers, for ray sets in the tools, the
// validator and the tests (the runtime itself draws none).
//
// SplitMix64 (Steele, Lea and Flood 2014), mapped to doubles by hand: <random>'s distributions
// differ between standard libraries, and the rays must be the same everywhere.
#pragma once

#include <cstdint>

namespace qbvh16 {

struct SplitMix64 {
  uint64_t state;

  uint64_t next() {
    uint64_t z = (state += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
  }
  double uniform() { return double(next() >> 11) * 0x1.0p-53; }  // [0, 1)
};

}  // namespace qbvh16
