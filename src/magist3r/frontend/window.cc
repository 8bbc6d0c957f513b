#include "magist3r/frontend/window.h"

#include "magist3r/util/check.h"

namespace magist3r {

void WindowOptions::Check() const {
  MAGIST3R_REQUIRE(frame_stride >= 1, "--stride must be >= 1, got ",
                   frame_stride);
  MAGIST3R_REQUIRE(window_size >= 2, "--window must be >= 2, got ",
                   window_size);
  MAGIST3R_REQUIRE(overlap >= 1 && overlap < window_size,
                   "--overlap must be in [1, --window - 1] = [1, ",
                   window_size - 1, "], got ", overlap);
}

std::vector<Window> PlanWindows(int num_frames, const WindowOptions& options) {
  options.Check();
  std::vector<int> taken;
  for (int f = 0; f < num_frames; f += options.frame_stride) taken.push_back(f);
  std::vector<Window> windows;
  const int n = static_cast<int>(taken.size());
  const int step = options.window_size - options.overlap;
  for (int start = 0; start < n; start += step) {
    Window w;
    w.index = static_cast<int>(windows.size());
    w.shared_with_previous = windows.empty() ? 0 : options.overlap;
    const int stop = std::min(n, start + options.window_size);
    if (!windows.empty() && stop - start <= options.overlap) break;  // nothing new
    for (int i = start; i < stop; ++i) w.frames.push_back(taken[i]);
    w.keyframe = static_cast<int>(w.frames.size()) / 2;
    windows.push_back(std::move(w));
    if (stop == n) break;
  }
  return windows;
}

}  // namespace magist3r
