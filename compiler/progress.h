// progress.h - a progress bar on stderr for the long stages, drawn only on a terminal: the
// stage, the share done and the rate, in the stage's items (triangles, primitives) a second.
//
// Workers call advance() from any thread (one relaxed atomic add); a drawing thread redraws
// the bar ten times a second, so the hot loops never touch the terminal. A stage of several
// passes advances each pass by its share of the items, so the rate is items of the stage a
// second, whichever pass runs.
#pragma once

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <cstdio>
#include <mutex>
#include <string>
#include <thread>

namespace qbvh16::compiler {

class Progress {
 public:
  // A disabled Progress costs one atomic add per advance() and draws nothing.
  // total: the stage's items; unit: what they are, for the rate ("tri", "prim").
  Progress(std::string stage, uint64_t total, bool enabled, std::string unit = "")
      : stage_(std::move(stage)), unit_(std::move(unit)), total_(total), start_(std::chrono::steady_clock::now()) {
    if (enabled && total > 0) drawer_ = std::thread([this] { draw_loop(); });
  }
  ~Progress() {
    if (drawer_.joinable()) {
      {
        std::lock_guard<std::mutex> lock(mutex_);
        done_ = true;
      }
      wake_.notify_one();
      drawer_.join();
      std::fprintf(stderr, "\r%*s\r", 72, "");
    }
  }
  Progress(const Progress&) = delete;
  Progress& operator=(const Progress&) = delete;

  void advance(uint64_t n) { count_.fetch_add(n, std::memory_order_relaxed); }
  // Advances to `share` (0..1) of the total: for a stage of several passes, each of which
  // knows how far into the stage it ends rather than how many items it did.
  void reach(double share) {
    const uint64_t done = uint64_t(share * double(total()));
    uint64_t seen = count_.load(std::memory_order_relaxed);
    while (seen < done && !count_.compare_exchange_weak(seen, done, std::memory_order_relaxed)) {}
  }
  uint64_t total() const { return total_.load(std::memory_order_relaxed); }
  void set_total(uint64_t total) { total_.store(total, std::memory_order_relaxed); }

 private:
  void draw_loop() {
    std::unique_lock<std::mutex> lock(mutex_);
    while (!wake_.wait_for(lock, std::chrono::milliseconds(100), [this] { return done_; })) {
      const uint64_t total = std::max<uint64_t>(1, this->total());
      const uint64_t done = std::min(count_.load(std::memory_order_relaxed), total);
      const double f = double(done) / double(total);
      const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
      const int filled = int(f * 30);
      std::fprintf(stderr, "\rqbvh16: %-9s [%.*s%*s] %3d%%  %7.2f M%s/s", stage_.c_str(), filled,
                   "==============================", 30 - filled, "", int(f * 100),
                   seconds > 0 ? double(done) / seconds * 1e-6 : 0.0, unit_.c_str());
      std::fflush(stderr);
    }
  }

  std::string stage_, unit_;
  std::atomic<uint64_t> total_;
  std::chrono::steady_clock::time_point start_;
  std::atomic<uint64_t> count_{0};
  std::mutex mutex_;
  std::condition_variable wake_;
  bool done_ = false;
  std::thread drawer_;
};

}  // namespace qbvh16::compiler
