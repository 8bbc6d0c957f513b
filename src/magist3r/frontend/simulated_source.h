// The `simulated` point-map source: ground-truth depth and poses of a dataset,
// degraded the way a feed-forward 3R model (VGGT) errs. For tests and
// benchmarks of everything downstream of the network.
//
// It is no oracle: what it knows of its own error comes from what a network
// can see in the images, and its errors are correlated over time the way a
// network's are. Every draw comes from generators seeded with `seed`, a fixed
// hash of the agent name and the window's first frame, so runs are repeatable
// on every standard library and in any thread order.
//
// Per pixel, a difficulty h >= 0 from cues a network sees (computed on the
// ground-truth depth and the image, never on the error):
//   h = w_texture * (low texture: t0 / (t0 + blurred |grad I|))
//     + w_grazing * (1 - |cos| of the viewing angle to the surface)
//     + w_edge    * exp(-distance to a depth edge / 3 px)
//     + w_depth   * max(0, depth / median depth of the window - 1)
//     + w_position * (frame position in the window, 0 .. 1)
// (the weights are fixed; see kCue* in the .cc). Errors grow with it:
//  - depth: d = s * d_gt * (1 + depth_sigma * (1 + difficulty_gain * h) * N)
//    * (1 + (0.5 + 0.5 h) D(u, v)) * (1 + B(d)), with D a smooth field per frame (three
//    plane waves, peak |D| = distortion_amplitude) and B the window's depth
//    bias (below); a pixel is an outlier (d = s d_gt q, |log q| in [0.1,
//    log 2]) with probability min(0.5, outlier_fraction * h / 0.5);
//  - confidence: 1 + 9 exp(-h * exp(confidence_noise * N)); outliers where
//    the cues look good keep a high confidence, as a network's do;
//  - the per-pixel draws (noise N, outliers, confidence noise) belong to the
//    frame, not the window: a network's error is a function of the image, so
//    a frame shared by two windows errs alike in both; a part of the noise
//    (0.3 of N's weight) and the distortion field D are the window's own.
// Per window (independent draws): scale s = exp(N(0, scale_log_sigma)) of
// depth and translation; one focal factor 1 + N(0, focal_sigma); the
// principal point at the image centre; frame 0 is the window frame exactly;
// every other frame gets a rotation error of RMS rotation_sigma_deg and a
// translation error of RMS translation_sigma_rel times the window's extent.
// Correlated errors (Ornstein-Uhlenbeck random walks over the sequence's frame
// index, stationary standard deviation as given, correlation length
// drift_frames; evaluated at the window's first frame, so consecutive windows
// err alike):
//  - a rotation-rate bias (deg per frame, each axis): frame i turns by
//    (f_i - f_0) * omega, a systematic rotation drift;
//  - a translation scale bias: translations x (1 + tau) against the depth;
//  - a depth bias: B(d) = beta * (d / median depth - 1), surfaces nearer and
//    farther than the window's median are biased opposite ways.
// Joint windows (frames of several agents, for the `joint` merge): the frames
// of each other agent are placed by their ground truth only as far as they
// see what the first frame sees. With o the ground-truth view overlap of that
// agent's first frame with frame 0 (share of its pixels visible, unoccluded,
// in frame 0, both ways, the mean): o >= joint_good_overlap, the intra-window
// errors; below it, an extra rigid error of the whole group, RMS
// joint_rotation_deg * q^2 and joint_translation_rel * q^2 times the window
// extent with q = 1 - o / joint_good_overlap; o < joint_no_overlap: a
// confidently wrong pose (rotation 20-60 degrees, translation 0.5-1.5 window
// extents) with unchanged confidence. A merge that trusts it fails the way it
// would with a network.
// Point maps: the noisy depth unprojected with the noisy camera and placed
// with the noisy pose, so points, depth and cameras agree as VGGT's "points
// from depth" do. The prediction is at `width` pixels wide (default 518, the
// network's width; 0 = the dataset's resolution), ground-truth depth
// resampled by nearest neighbour, RGB by area averaging.
//
// Presets (SimulatedSourceOptions::Preset):
//  - "mild": the magnitudes this source had before (0.3 deg, 1 % of the
//    extent, 1 % depth noise, 1 % outliers), no correlated errors; the cue
//    model and the joint-window model as in the others.
//  - "vggt-like" (the default): chosen so that one agent on a replica-like
//    generated scene (2 agents x 20 s, windows of 10 frames, stride 5) ends
//    at a per-agent ATE of a few cm, the range the MAGiSt3R paper reports for
//    VGGT-SLAM on ReplicaMultiagent (Table "Tracking results on
//    ReplicaMultiagent (single-agent)": 2.64-9.07 cm, mean 5.0-6.7 cm per
//    agent) and AriaMultiagent (3.78-11.55 cm); per-frame rotation errors
//    around 1 degree, as VGGT's camera AUC@30 of about 0.9 on indoor and
//    object benchmarks implies for short windows; depth errors of a few per
//    cent (relative). docs/benchmarks.md states what this gives.
//  - "hard": about twice the vggt-like errors and correlations.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "magist3r/frontend/point_map_source.h"

namespace magist3r {

struct SimulatedSourceOptions {
  // Output width in pixels (height keeps the aspect ratio); 0 = native.
  int width = 518;
  // Standard deviation of log(scale) of each window.
  double scale_log_sigma = 0.3;
  // Per-pixel multiplicative depth noise at difficulty 0 (relative std).
  double depth_sigma = 0.012;
  // How much noise and outliers grow per unit of difficulty.
  double difficulty_gain = 2.0;
  // Peak relative amplitude of the smooth depth distortion field.
  double distortion_amplitude = 0.03;
  // Outlier rate at a typical difficulty (0.5).
  double outlier_fraction = 0.015;
  // Log-normal noise of the difficulty the confidence is computed from.
  double confidence_noise = 0.35;
  // RMS rotation error per frame, degrees.
  double rotation_sigma_deg = 0.6;
  // RMS translation error per frame, relative to the window's extent.
  double translation_sigma_rel = 0.02;
  // Relative standard deviation of the focal length.
  double focal_sigma = 0.03;
  // Correlated errors: stationary standard deviations of the random walks.
  double drift_rotation_deg_per_frame = 0.01;
  double drift_translation_scale = 0.03;
  double drift_depth_bias = 0.02;
  // Correlation length of the random walks, in sequence frames (> 0).
  double drift_frames = 150;
  // Joint windows: see the header.
  double joint_good_overlap = 0.3;
  double joint_no_overlap = 0.02;
  double joint_rotation_deg = 15;
  double joint_translation_rel = 0.3;
  // Seed of every draw.
  std::uint64_t seed = 0;

  // The options of a preset: "mild", "vggt-like" or "hard"; throws
  // magist3r::Error naming `what` (e.g. "--sim-preset") and the presets.
  static SimulatedSourceOptions Preset(const std::string& name, const std::string& what = "preset");
  static std::vector<std::string> PresetNames();
  // Sets one field by name (e.g. "depth_sigma", "seed") from text; throws
  // naming `what`, the field and its valid range for an unknown field or a
  // bad value.
  void Set(const std::string& field, const std::string& value, const std::string& what = "--sim");
  static std::vector<std::string> FieldNames();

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

// The ground-truth view overlap of two frames: the share of frame b's valid
// pixels (every `pixel_stride`-th) whose surface point lies inside frame a's
// image, in front of it, and not hidden (frame a's ground-truth depth there
// within 5 %). Cameras and depth at one resolution per frame.
double GroundTruthViewOverlap(const DepthImage& depth_a, const PinholeCamera& camera_a,
                              const Rigid3d& world_from_a, const DepthImage& depth_b,
                              const PinholeCamera& camera_b, const Rigid3d& world_from_b,
                              int pixel_stride = 4);

// Spearman rank correlation of two equally long series (0 for fewer than 2).
double SpearmanCorrelation(const std::vector<double>& x, const std::vector<double>& y);

}  // namespace magist3r
