// The "3R backbone" interface: a point-map source turns a window of frames
// into per-frame depth, confidence, intrinsics, poses in the window's frame and
// point maps. Sources are chosen by name (CreatePointMapSource):
//   "simulated" ground truth degraded the way a feed-forward model errs
//   "rgbd"      sensor depth + RGB-D odometry inside the window (Open3D)
//   "vggt"      the VGGT network (needs the released weights)
#pragma once

#include <memory>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Core>

#include "magist3r/geometry/camera.h"
#include "magist3r/geometry/rigid3d.h"
#include "magist3r/io/dataset.h"
#include "magist3r/io/image.h"

namespace magist3r {

// What a source gets for one window.
struct WindowInput {
  // The agent's sequence (sources that use ground truth or depth read it).
  const AgentSequence* sequence = nullptr;
  // A joint window (frames of several agents, for the `joint` inter-agent
  // merge): the sequence of each frame. Empty: every frame is of `sequence`.
  std::vector<const AgentSequence*> frame_sequences;
  std::vector<int> frames;        // sequence frame indices
  std::vector<RgbImage> rgb;      // one per frame, full resolution
  std::vector<DepthImage> depth;  // empty, or one per frame (sensor/rendered depth)
  int window_index = 0;

  // The sequence frame i belongs to.
  const AgentSequence& SequenceOf(std::size_t i) const;
};

// A dense feature tensor kept for learned components (e.g. VGGT tokens).
struct FeatureTensor {
  std::string name;
  std::vector<std::int64_t> shape;
  std::vector<float> data;
};

// One frame of a prediction, at the source's resolution.
struct FramePrediction {
  int frame = 0;  // sequence frame index
  PinholeCamera camera;
  // The camera in the window frame: window frame = first camera of the window,
  // in the source's (unknown, unless metric) scale.
  Rigid3d window_from_cam;
  DepthImage depth;            // z-depth, window units; 0 = invalid
  ConfidenceImage confidence;  // >= 0, larger is better; 0 for invalid pixels
  RgbImage rgb;                // the frame at the source's resolution
  // Points in the window frame, row-major, NaN for invalid pixels.
  std::vector<Eigen::Vector3f> point_map;
  std::vector<FeatureTensor> features;
};

struct WindowPrediction {
  std::vector<FramePrediction> frames;
  // True when depth and translations are in metres (RGB-D); monocular sources
  // have an unknown per-window scale.
  bool metric_scale = false;
  // Non-finite values the source produced and that were replaced by invalid pixels.
  std::int64_t non_finite_pixels = 0;
};

class PointMapSource {
 public:
  virtual ~PointMapSource() = default;
  virtual std::string name() const = 0;
  // True if Predict needs WindowInput::depth.
  virtual bool NeedsDepth() const = 0;
  // True if one instance may serve several agents' threads at once (then a
  // run creates one source for all agents, e.g. one network in memory).
  virtual bool ThreadSafe() const { return false; }
  // True if Predict accepts joint windows (WindowInput::frame_sequences: frames
  // from several agents, in any order). Sources that need the frames between
  // window frames (rgbd odometry) do not.
  virtual bool SupportsJointWindows() const { return false; }
  virtual WindowPrediction Predict(const WindowInput& input) = 0;
};

// Reads a joint window: frame i is frame frames[i].second of sequence
// frames[i].first (RGB, and depth when `need_depth`); `sequence` is the first
// frame's. Throws magist3r::Error from the reader for a frame that cannot be read.
WindowInput ReadJointWindow(const std::vector<std::pair<const AgentSequence*, int>>& frames,
                            bool need_depth, int window_index);

// Replaces non-finite depth/confidence/points by invalid pixels (depth 0,
// confidence 0, NaN point) and returns how many pixels were affected.
std::int64_t SanitizePrediction(FramePrediction& frame);

}  // namespace magist3r
