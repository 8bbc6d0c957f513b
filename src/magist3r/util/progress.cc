#include "magist3r/util/progress.h"

#include <unistd.h>

#include <cstdio>

namespace magist3r {

ProgressBar::ProgressBar(std::string label, std::size_t total, bool enabled)
    : label_(std::move(label)),
      total_(total),
      enabled_(enabled),
      tty_(isatty(fileno(stderr)) != 0),
      start_(std::chrono::steady_clock::now()),
      last_draw_(start_) {}

ProgressBar::~ProgressBar() { Finish(); }

std::size_t ProgressBar::count() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return count_;
}

void ProgressBar::Tick(std::size_t n) {
  std::lock_guard<std::mutex> lock(mutex_);
  count_ += n;
  if (!enabled_ || finished_) return;
  const auto now = std::chrono::steady_clock::now();
  if (tty_) {
    if (now - last_draw_ < std::chrono::milliseconds(100)) return;
  } else {
    if (total_ == 0) return;
    const std::size_t decile = count_ * 10 / total_;
    if (decile <= last_drawn_decile_) return;
    last_drawn_decile_ = decile;
  }
  last_draw_ = now;
  DrawLocked(false);
}

void ProgressBar::Finish() {
  std::lock_guard<std::mutex> lock(mutex_);
  if (finished_) return;
  finished_ = true;
  if (enabled_) DrawLocked(true);
}

void ProgressBar::DrawLocked(bool final_draw) {
  const double elapsed =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
  const double rate = elapsed > 0 ? static_cast<double>(count_) / elapsed : 0.0;
  std::string line = label_ + " ";
  if (total_ > 0) {
    constexpr int kWidth = 24;
    const double frac = std::min(1.0, static_cast<double>(count_) / static_cast<double>(total_));
    const int filled = static_cast<int>(frac * kWidth);
    line += "[";
    for (int i = 0; i < kWidth; ++i) line += i < filled ? '=' : (i == filled ? '>' : ' ');
    line += "] ";
  }
  char buf[128];
  if (total_ > 0) {
    const double eta = rate > 0 ? static_cast<double>(total_ - std::min(count_, total_)) / rate : 0;
    std::snprintf(buf, sizeof(buf), "%zu/%zu  %.1f it/s  %s %.0fs", count_, total_, rate,
                  final_draw ? "took" : "eta", final_draw ? elapsed : eta);
  } else {
    std::snprintf(buf, sizeof(buf), "%zu  %.1f it/s  %.0fs", count_, rate, elapsed);
  }
  line += buf;
  if (tty_) {
    std::fprintf(stderr, "\r%s\033[K%s", line.c_str(), final_draw ? "\n" : "");
  } else {
    std::fprintf(stderr, "%s\n", line.c_str());
  }
  std::fflush(stderr);
}

}  // namespace magist3r
