// Cutting an agent's video into windows.
//
// Frames are taken every `frame_stride`-th frame of the sequence; window k
// holds `window_size` consecutive taken frames and shares its first `overlap`
// frames with window k-1. The last window may be shorter than `window_size`:
// it is used (never dropped) as long as it brings at least one new frame.
// The keyframe of a window is its middle frame.
#pragma once

#include <vector>

namespace magist3r {

struct WindowOptions {
  // Take every frame_stride-th frame of the video (s in the paper, >= 1).
  int frame_stride = 5;
  // Frames per window (m, >= 2).
  int window_size = 10;
  // Frames shared by consecutive windows (o, 1 <= o < m).
  int overlap = 1;

  void Check() const;
};

struct Window {
  int index = 0;
  // Sequence frame indices, increasing.
  std::vector<int> frames;
  // Position in `frames` of the keyframe (the middle frame).
  int keyframe = 0;
  // How many leading frames are shared with the previous window (0 for the first).
  int shared_with_previous = 0;
};

// Plans the windows for a sequence of `num_frames` frames.
std::vector<Window> PlanWindows(int num_frames, const WindowOptions& options);

}  // namespace magist3r
