// Submaps: what one window becomes once predicted and filtered.
//
// A submap keeps, in its own frame (the window's first camera, source scale):
//  - every frame's pose `submap_from_cam`, camera and timestamp;
//  - a coloured point cloud of the confident pixels of all frames,
//    voxel-downsampled to a point budget;
//  - dense data (depth, confidence, point map, RGB at the source's
//    resolution) only for the frames that merging and retrieval need: the
//    frames shared with the previous and the next window and the keyframe.
//    DropDenseExceptKeyframe() frees the rest once the next submap has been
//    merged, so memory per submap is bounded (MemoryBytes reports it);
//  - the source's feature tensors for the keyframe, when it has any.
#pragma once

#include <cstddef>
#include <string>
#include <vector>

#include "magist3r/frontend/point_map_source.h"
#include "magist3r/frontend/window.h"
#include "magist3r/geometry/point_cloud.h"

namespace magist3r {

struct SubmapOptions {
  // Confidence filter. A pixel is kept when its confidence is at least
  // max(min_confidence, the confidence_percentile-th percentile of the window's
  // valid pixels). Default: drop the lowest 25 % of each window, as VGGT-SLAM
  // does; VGGT's own confidences are >= 1, so min_confidence = 1 keeps all.
  double confidence_percentile = 25.0;
  double min_confidence = 0.0;
  // Voxel size for the submap cloud relative to the window's median depth.
  double voxel_fraction = 0.01;
  // Maximum points kept per submap (the voxel grows until it fits).
  int max_points = 60000;
  // A point of the submap cloud is kept only when at least this many of the
  // window's frames put a confident point in its cell (1: every point; cells
  // of the voxel or three pixel footprints at the median depth, the larger). A network's
  // per-pixel depth outliers land alone in free space; a surface is seen by
  // several frames of a window. Without this filter 1.5 % outlier pixels
  // (the simulated source's vggt-like rate) made 17-25 % of the points that
  // the map server's free-space check compares contradict true links (an
  // 8-agent office of the tuning split); with 2 frames 8-12 %, with 3 2-6 %
  // (docs/benchmarks.md, "Linking").
  int min_voxel_frames = 3;

  void Check() const;
};

struct SubmapFrame {
  int frame = 0;
  double timestamp = 0;
  PinholeCamera camera;
  Rigid3d submap_from_cam;
};

struct DenseFrame {
  int frame = 0;
  PinholeCamera camera;
  Rigid3d submap_from_cam;
  DepthImage depth;
  ConfidenceImage confidence;
  RgbImage rgb;
  std::vector<Eigen::Vector3f> point_map;  // submap frame, NaN = invalid
};

struct Submap {
  int id = 0;
  std::string agent;
  int window_index = 0;
  bool metric_scale = false;
  std::vector<SubmapFrame> frames;
  int keyframe = 0;                 // index into frames
  int shared_with_previous = 0;     // leading frames shared with the previous submap
  PointCloud points;                // submap frame
  double voxel_size = 0;            // voxel used for `points`, submap units
  double median_depth = 0;          // over the confident pixels, submap units
  double confidence_threshold = 0;  // the threshold that was applied
  std::vector<DenseFrame> dense;
  std::vector<FeatureTensor> keyframe_features;

  const SubmapFrame& Keyframe() const { return frames[keyframe]; }
  // Dense data of a sequence frame, or nullptr if not kept.
  const DenseFrame* Dense(int frame) const;
  // Frees the dense data of every frame but the keyframe.
  void DropDenseExceptKeyframe();
  // Frees all dense data but the keyframe's depth (and its camera and pose).
  void KeepKeyframeDepthOnly();
  std::size_t MemoryBytes() const;
};

// Builds a submap from a window's prediction. Frames listed in
// `keep_dense_frames` (sequence indices) keep their dense data; the keyframe
// always does.
Submap BuildSubmap(WindowPrediction prediction, const Window& window, const AgentSequence& seq,
                   const std::vector<int>& keep_dense_frames, const SubmapOptions& options,
                   int id);

}  // namespace magist3r
