// A text progress bar for long work, drawn on stderr:
//   agent_0 [=========>          ] 48/100  12.3 it/s  eta 4s
// It redraws at most every 100 ms when stderr is a terminal and every 10% of the
// work otherwise (so CI logs stay short). Thread-safe: Tick() may be called from
// several threads.
#pragma once

#include <chrono>
#include <cstddef>
#include <mutex>
#include <string>

namespace magist3r {

class ProgressBar {
 public:
  // `total` may be 0 when unknown (then only the count and rate are shown).
  // `enabled=false` draws nothing (for quiet runs and tests).
  ProgressBar(std::string label, std::size_t total, bool enabled = true);
  ~ProgressBar();  // Finishes the bar if Finish() was not called.
  ProgressBar(const ProgressBar&) = delete;
  ProgressBar& operator=(const ProgressBar&) = delete;

  void Tick(std::size_t n = 1);
  // Draws the final state and a newline.
  void Finish();
  std::size_t count() const;

 private:
  void DrawLocked(bool final_draw);

  std::string label_;
  std::size_t total_;
  bool enabled_;
  bool tty_;
  bool finished_ = false;
  std::size_t count_ = 0;
  std::size_t last_drawn_decile_ = 0;
  std::chrono::steady_clock::time_point start_;
  std::chrono::steady_clock::time_point last_draw_;
  mutable std::mutex mutex_;
};

}  // namespace magist3r
