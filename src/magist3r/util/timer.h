// Wall-clock timing of pipeline stages and peak memory of the process.
#pragma once

#include <chrono>
#include <cstdint>
#include <map>
#include <string>

namespace magist3r {

class Timer {
 public:
  Timer() : start_(std::chrono::steady_clock::now()) {}
  void Restart() { start_ = std::chrono::steady_clock::now(); }
  double Seconds() const {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
  }

 private:
  std::chrono::steady_clock::time_point start_;
};

// Accumulated seconds and call counts per named stage (not thread-safe; one per owner).
class StageTimes {
 public:
  void Add(const std::string& stage, double seconds) {
    auto& e = entries_[stage];
    e.seconds += seconds;
    e.count += 1;
  }
  struct Entry {
    double seconds = 0;
    std::int64_t count = 0;
  };
  const std::map<std::string, Entry>& entries() const { return entries_; }

 private:
  std::map<std::string, Entry> entries_;
};

// Peak resident set size of this process in bytes (VmHWM), 0 if unknown.
std::int64_t PeakRssBytes();
// Current resident set size in bytes (VmRSS), 0 if unknown.
std::int64_t CurrentRssBytes();

}  // namespace magist3r
