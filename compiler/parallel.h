// parallel.h - a static-partition parallel for: items are independent, so the result does
// not depend on the thread count.
#pragma once

#include <algorithm>
#include <atomic>
#include <cstdint>
#include <thread>
#include <vector>

namespace qbvh16::compiler {

// body(begin, end) over consecutive ranges of [0, count), one per thread (at most `threads`,
// none shorter than 1024 items unless there is only one).
template <class Body>
void parallel_ranges(uint64_t count, unsigned threads, const Body& body) {
  const uint64_t n = std::max<uint64_t>(1, std::min<uint64_t>(threads, count / 1024));
  if (n <= 1) {
    body(uint64_t(0), count);
    return;
  }
  std::vector<std::thread> pool;
  for (uint64_t t = 0; t < n; ++t) pool.emplace_back([&, t] { body(count * t / n, count * (t + 1) / n); });
  for (std::thread& th : pool) th.join();
}

// body(i) for each i in [0, count), threads taking `grain` items at a time as they finish: for
// items of very unequal cost. Items must be independent (each writes only its own results), so
// the result does not depend on who ran which.
template <class Body>
void parallel_dynamic(uint64_t count, unsigned threads, uint64_t grain, const Body& body) {
  std::atomic<uint64_t> next{0};
  auto work = [&] {
    for (uint64_t begin; (begin = next.fetch_add(grain)) < count;)
      for (uint64_t i = begin; i < std::min(count, begin + grain); ++i) body(i);
  };
  const uint64_t n = std::max<uint64_t>(1, std::min<uint64_t>(threads, (count + grain - 1) / grain));
  std::vector<std::thread> pool;
  for (uint64_t t = 1; t < n; ++t) pool.emplace_back(work);
  work();
  for (std::thread& th : pool) th.join();
}

template <class Body>
void parallel_for(uint64_t count, unsigned threads, const Body& body) {
  parallel_ranges(count, threads, [&](uint64_t begin, uint64_t end) {
    for (uint64_t i = begin; i < end; ++i) body(i);
  });
}

}  // namespace qbvh16::compiler
