// The `rgbd` point-map source: the dataset's depth (an RGB-D sensor, or
// rendered depth) plus RGB-D odometry between consecutive frames of the window
// (Open3D, hybrid photometric + geometric term), composed to window poses;
// by default the odometry also steps through the video frames between two
// window frames (the frame stride would otherwise be one large jump).
// Real tracking, no weights, metric scale (merges use SE(3)).
//
// Confidence: 0 where depth is invalid; elsewhere
//   1 + 9 * fitness * 1 / (1 + (d / depth_falloff)^2)
// where fitness in [0,1] is the fraction of the frame's valid pixels that,
// moved by the estimated odometry into the previous frame, land on a depth
// within fitness_tolerance (the first frame of a window has fitness 1), so
// far pixels (noisier depth) and badly tracked frames count less. A failed
// odometry step keeps the previous pose and gives the frame confidence 0.
#pragma once

#include "magist3r/frontend/point_map_source.h"

namespace magist3r {

struct RgbdSourceOptions {
  // Work at most this wide (downscaled, aspect kept); 0 = native.
  int max_width = 640;
  // Depth beyond this (metres) is ignored.
  double max_depth = 6.0;
  // Metres: depth agreement for the fitness of an odometry step.
  double fitness_tolerance = 0.03;
  // Metres: distance at which the confidence has halved.
  double depth_falloff = 4.0;
  // Track through every video frame between two window frames (as a tracker
  // at the camera's rate does) instead of jumping frame_stride frames at once.
  bool track_intermediate_frames = true;
  // Odometry: iterations per pyramid level, coarse to fine.
  std::vector<int> iterations = {20, 10, 5};

  void Check() const;
};

class RgbdSource : public PointMapSource {
 public:
  explicit RgbdSource(const RgbdSourceOptions& options);
  std::string name() const override { return "rgbd"; }
  bool NeedsDepth() const override { return true; }
  WindowPrediction Predict(const WindowInput& input) override;

  // Odometry steps that failed so far.
  int failed_steps() const { return failed_steps_; }

 private:
  RgbdSourceOptions options_;
  int failed_steps_ = 0;
};

}  // namespace magist3r
