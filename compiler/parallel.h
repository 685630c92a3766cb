// parallel.h - a static-partition parallel for: items are independent, so the result does
// not depend on the thread count.
#pragma once

#include <algorithm>
#include <cstdint>
#include <thread>
#include <vector>

namespace qbvh16::compiler {

template <class Body>
void parallel_for(uint64_t count, unsigned threads, const Body& body) {
  const uint64_t n = std::max<uint64_t>(1, std::min<uint64_t>(threads, count / 1024));
  if (n <= 1) {
    for (uint64_t i = 0; i < count; ++i) body(i);
    return;
  }
  std::vector<std::thread> pool;
  for (uint64_t t = 0; t < n; ++t)
    pool.emplace_back([&, t] {
      const uint64_t begin = count * t / n, end = count * (t + 1) / n;
      for (uint64_t i = begin; i < end; ++i) body(i);
    });
  for (std::thread& th : pool) th.join();
}

}  // namespace qbvh16::compiler
