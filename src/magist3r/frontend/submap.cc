#include "magist3r/frontend/submap.h"

#include <algorithm>
#include <cmath>

#include "magist3r/geometry/voxel_grid.h"
#include "magist3r/util/check.h"

namespace magist3r {

void SubmapOptions::Check() const {
  MAGIST3R_REQUIRE(confidence_percentile >= 0 && confidence_percentile < 100,
                   "--conf-percentile must be in [0, 100), got ",
                   confidence_percentile);
  MAGIST3R_REQUIRE(std::isfinite(min_confidence) && min_confidence >= 0,
                   "--min-conf must be >= 0, got ", min_confidence);
  MAGIST3R_REQUIRE(voxel_fraction > 0 && voxel_fraction < 1,
                   "option voxel_fraction must be in (0, 1), got ", voxel_fraction);
  MAGIST3R_REQUIRE(max_points >= 100, "--submap-points must be >= 100, got ",
                   max_points);
  MAGIST3R_REQUIRE(min_voxel_frames >= 1, "--min-voxel-frames must be >= 1, got ", min_voxel_frames);
}

const DenseFrame* Submap::Dense(int frame) const {
  for (const DenseFrame& d : dense)
    if (d.frame == frame) return &d;
  return nullptr;
}

void Submap::DropDenseExceptKeyframe() {
  const int key = frames[keyframe].frame;
  dense.erase(std::remove_if(dense.begin(), dense.end(),
                             [key](const DenseFrame& d) { return d.frame != key; }),
              dense.end());
}

void Submap::KeepKeyframeDepthOnly() {
  DropDenseExceptKeyframe();
  for (DenseFrame& d : dense) {
    d.confidence = ConfidenceImage();
    d.rgb = RgbImage();
    d.point_map.clear();
    d.point_map.shrink_to_fit();
  }
}

std::size_t Submap::MemoryBytes() const {
  std::size_t bytes = sizeof(Submap) + frames.size() * sizeof(SubmapFrame);
  bytes += points.points.size() * sizeof(Eigen::Vector3f) + points.colors.size() * 3 +
           points.confidence.size() * sizeof(float);
  for (const DenseFrame& d : dense) {
    bytes += sizeof(DenseFrame) + d.depth.data.size() * sizeof(float) +
             d.confidence.data.size() * sizeof(float) + d.rgb.data.size() +
             d.point_map.size() * sizeof(Eigen::Vector3f);
  }
  for (const FeatureTensor& f : keyframe_features) bytes += f.data.size() * sizeof(float);
  return bytes;
}

Submap BuildSubmap(WindowPrediction prediction, const Window& window, const AgentSequence& seq,
                   const std::vector<int>& keep_dense_frames, const SubmapOptions& options,
                   int id) {
  options.Check();
  MAGIST3R_CHECK(prediction.frames.size() == window.frames.size());
  Submap s;
  s.id = id;
  s.agent = seq.name();
  s.window_index = window.index;
  s.metric_scale = prediction.metric_scale;
  s.keyframe = window.keyframe;
  s.shared_with_previous = window.shared_with_previous;

  // Confidence threshold over the window's valid pixels.
  std::vector<float> confs;
  for (const FramePrediction& f : prediction.frames)
    for (float c : f.confidence.data)
      if (c > 0) confs.push_back(c);
  double threshold = options.min_confidence;
  if (!confs.empty() && options.confidence_percentile > 0) {
    const std::size_t k = std::min(
        confs.size() - 1, static_cast<std::size_t>(options.confidence_percentile / 100.0 * confs.size()));
    std::nth_element(confs.begin(), confs.begin() + static_cast<std::ptrdiff_t>(k), confs.end());
    threshold = std::max(threshold, static_cast<double>(confs[k]));
  }
  s.confidence_threshold = threshold;

  PointCloud all;
  std::vector<float> depths;
  std::vector<int> source_frame;  // per point of `all`: its frame in the window
  for (FramePrediction& f : prediction.frames) {
    SubmapFrame sf;
    sf.frame = f.frame;
    sf.timestamp = seq.Timestamp(f.frame);
    sf.camera = f.camera;
    sf.submap_from_cam = f.window_from_cam;
    s.frames.push_back(sf);
    const std::size_t npix = f.point_map.size();
    for (std::size_t i = 0; i < npix; ++i) {
      const float c = f.confidence.data[i];
      if (!(c > 0) || c < threshold || !f.point_map[i].allFinite()) continue;
      all.points.push_back(f.point_map[i]);
      all.colors.emplace_back(f.rgb.data[3 * i], f.rgb.data[3 * i + 1], f.rgb.data[3 * i + 2]);
      all.confidence.push_back(c);
      depths.push_back(f.depth.data[i]);
      source_frame.push_back(static_cast<int>(s.frames.size()) - 1);
    }
  }
  if (!depths.empty()) {
    std::nth_element(depths.begin(), depths.begin() + depths.size() / 2, depths.end());
    s.median_depth = depths[depths.size() / 2];
  }
  if (!all.empty()) {
    const double voxel = std::max(1e-9, options.voxel_fraction * s.median_depth);
    // Support is counted on a grid of at least three pixel footprints at the
    // median depth, so that a surface keeps its points at any resolution
    // (a 1 % voxel holds less than one pixel of a frame at 128 px focal).
    double focal = 0;
    for (const SubmapFrame& f : s.frames) focal += 0.5 * (f.camera.fx + f.camera.fy) / s.frames.size();
    const double support_voxel = focal > 0 ? std::max(voxel, 3.0 * s.median_depth / focal) : voxel;
    s.points = VoxelDownsampleToBudget(KeepSupportedPoints(all, source_frame, support_voxel, options.min_voxel_frames),
                                       voxel, options.max_points, &s.voxel_size);
  }

  const int key_frame_index = window.frames[window.keyframe];
  for (std::size_t i = 0; i < prediction.frames.size(); ++i) {
    FramePrediction& f = prediction.frames[i];
    const bool keep = f.frame == key_frame_index ||
                      std::find(keep_dense_frames.begin(), keep_dense_frames.end(), f.frame) !=
                          keep_dense_frames.end();
    if (f.frame == key_frame_index) s.keyframe_features = std::move(f.features);
    if (!keep) continue;
    DenseFrame d;
    d.frame = f.frame;
    d.camera = f.camera;
    d.submap_from_cam = f.window_from_cam;
    d.depth = std::move(f.depth);
    d.confidence = std::move(f.confidence);
    d.rgb = std::move(f.rgb);
    d.point_map = std::move(f.point_map);
    s.dense.push_back(std::move(d));
  }
  return s;
}

}  // namespace magist3r
