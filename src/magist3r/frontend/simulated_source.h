// The `simulated` point-map source: ground-truth depth and poses of a dataset,
// degraded the way a feed-forward 3R model (VGGT) errs. For tests and
// benchmarks of everything downstream of the network.
//
// Error model, per window (every draw comes from a generator seeded with
// `seed`, the agent name and the window index, so runs are repeatable):
//  - Frame and scale: the window frame is its first camera; an unknown scale
//    s = exp(N(0, scale_log_sigma)) multiplies every depth and translation.
//  - Intrinsics: one focal factor (1 + N(0, focal_sigma)) for the window, fx=fy
//    scaled by it; the principal point at the image centre ((w-1)/2, (h-1)/2).
//  - Poses: frame 0 is exactly the window frame (identity), as VGGT predicts;
//    every other frame gets a rotation error of RMS angle rotation_sigma_deg
//    (random axis) and a translation error of RMS translation_sigma_rel times
//    the window's extent (largest camera distance from frame 0, in window units).
//  - Depth: d = s * d_gt * (1 + N(0, depth_sigma)) * (1 + D(u, v)) where D is a
//    smooth field per frame (three random plane waves of 0.5-1.5 cycles per
//    image) scaled to peak |D| = distortion_amplitude; a fraction
//    outlier_fraction of the valid pixels instead gets d = s * d_gt * q with
//    log(q) ~ U(-log 2, log 2) excluding |log q| < 0.1 (large errors).
//  - Confidence: with e = |d / (s d_gt) - 1| the relative error,
//    conf = 1 + 9 exp(-e / confidence_scale) u, u ~ U(0.7, 1); a fraction
//    outlier_confident_fraction of the outliers gets the confidence of an
//    accurate pixel instead (confidence is informative, not perfect).
//    Pixels without ground-truth depth get depth 0 and confidence 0.
//  - Point maps: the noisy depth unprojected with the noisy camera and placed
//    with the noisy pose, so points, depth and cameras agree as VGGT's
//    "points from depth" do.
// Joint windows (frames of several agents, for the `joint` inter-agent merge)
// are predicted the same way from the agents' ground truth, which must be in
// one world frame (true of generated scenes). Unlike a network, the source
// knows the relative pose of frames that see nothing in common: a merge that
// relies on it must check the result against the images (the map server
// compares it with the verified feature matches).
// The prediction is at `width` pixels wide (default 518, the network's width;
// 0 = the dataset's resolution), ground-truth depth resampled by nearest
// neighbour, RGB by area averaging.
#pragma once

#include <cstdint>

#include "magist3r/frontend/point_map_source.h"

namespace magist3r {

struct SimulatedSourceOptions {
  // Output width in pixels (height keeps the aspect ratio); 0 = native.
  int width = 518;
  // Standard deviation of log(scale) of each window.
  double scale_log_sigma = 0.3;
  // Per-pixel multiplicative depth noise (relative standard deviation).
  double depth_sigma = 0.01;
  // Peak relative amplitude of the smooth depth distortion field.
  double distortion_amplitude = 0.03;
  // Fraction of valid pixels that become outliers.
  double outlier_fraction = 0.01;
  // Fraction of outliers that keep a high confidence.
  double outlier_confident_fraction = 0.15;
  // RMS rotation error per frame, degrees.
  double rotation_sigma_deg = 0.3;
  // RMS translation error per frame, relative to the window's extent.
  double translation_sigma_rel = 0.01;
  // Relative standard deviation of the focal length.
  double focal_sigma = 0.02;
  // Relative error at which the confidence has dropped by e.
  double confidence_scale = 0.03;
  // Seed of every draw.
  std::uint64_t seed = 0;

  void Check() const;
};

class SimulatedSource : public PointMapSource {
 public:
  explicit SimulatedSource(const SimulatedSourceOptions& options);
  std::string name() const override { return "simulated"; }
  bool NeedsDepth() const override { return true; }
  bool SupportsJointWindows() const override { return true; }
  WindowPrediction Predict(const WindowInput& input) override;

 private:
  SimulatedSourceOptions options_;
};

}  // namespace magist3r
