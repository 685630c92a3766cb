// progress.h - a progress bar on stderr for the long stages, drawn only on a terminal.
//
// Workers call advance() from any thread (one relaxed atomic add); a drawing thread redraws
// the bar ten times a second, so the hot loops never touch the terminal.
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
  Progress(std::string stage, uint64_t total, bool enabled) : stage_(std::move(stage)), total_(total) {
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
      std::fprintf(stderr, "\r%*s\r", 60, "");
    }
  }
  Progress(const Progress&) = delete;
  Progress& operator=(const Progress&) = delete;

  void advance(uint64_t n) { count_.fetch_add(n, std::memory_order_relaxed); }

 private:
  void draw_loop() {
    std::unique_lock<std::mutex> lock(mutex_);
    while (!wake_.wait_for(lock, std::chrono::milliseconds(100), [this] { return done_; })) {
      const double f = std::min(1.0, double(count_.load(std::memory_order_relaxed)) / double(total_));
      const int filled = int(f * 30);
      std::fprintf(stderr, "\rqbvh16: %-9s [%.*s%*s] %3d%%", stage_.c_str(), filled,
                   "==============================", 30 - filled, "", int(f * 100));
      std::fflush(stderr);
    }
  }

  std::string stage_;
  uint64_t total_;
  std::atomic<uint64_t> count_{0};
  std::mutex mutex_;
  std::condition_variable wake_;
  bool done_ = false;
  std::thread drawer_;
};

}  // namespace qbvh16::compiler
