// The official MAGiSt3R reconstruction of one agent (ZoranGong/magist3r
// d28279d8, recon.py's main loop), torch-free: windows of the selected frames;
// the first window defines the global frame; every later window gets its
// references from the keyframe database by SALAD similarity, MAGMA predicts
// the window's points in the primary reference's frame, and the window is
// placed by RANSAC Sim(3) when the gates pass and the anchor frame agrees,
// else by the anchor frame, else frame by frame; frames keep their best-scored
// placement; a pose graph over the windows (anchor and loop edges) corrects
// them at the end.
//
// The networks come in through two interfaces, so that this layer needs no
// torch: a FeatureSource (what recon.py's Backbones return per frame, at the
// l2w resolution) and a Merger (MAGMA). Frame selection by covisibility
// (recon.py's select_frames, VGGT-Omega on frame pairs) is not here: the
// caller passes the frames to use.
#pragma once

#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "magist3r/geometry/sim3d.h"
#include "magist3r/official/keyframes.h"
#include "magist3r/official/registration.h"

namespace magist3r::official {

// One frame as recon.py's Backbones give it inside a window, at res x res
// (the MAGMA input size), row-major.
struct FrameFeatures {
  int frame = 0;
  std::vector<Eigen::Vector3f> world_points;  // the window's frame (VGGT-Omega's first camera)
  std::vector<Eigen::Vector3f> cam_points;    // the camera's frame
  std::vector<float> depth_conf;
  Eigen::Matrix4d window_from_cam = Eigen::Matrix4d::Identity();  // vggt_c2w
  // The camera at res x res (recon.py's covisibility reads it from the pose
  // encoding); only frame selection uses it.
  Eigen::Matrix3d intrinsics = Eigen::Matrix3d::Identity();
  std::vector<float> vggt_tokens;   // [grid^2, vggt_dim]
  std::vector<float> pose_tokens;   // [num_pose_tokens, vggt_dim]
  std::vector<float> salad_tokens;  // [grid^2, salad_dim]
  std::vector<float> descriptor;    // SALAD global descriptor, unit norm
  std::vector<std::uint8_t> rgb;    // [res, res, 3] colours of the cloud
  // Only when the backbones' last blocks are trained (MAGMA training): the
  // tokens that enter them, and the patch grids (MagmaBackbones' *_pre_tail).
  std::vector<float> vggt_pre_tail, salad_pre_tail;
  int patch_h = 0, patch_w = 0, salad_grid_h = 0, salad_grid_w = 0;
};

class FeatureSource {
 public:
  virtual ~FeatureSource() = default;
  // One forward pass over these frames (a window, plus the anchor frame).
  virtual std::vector<FrameFeatures> Predict(const std::vector<int>& frames) = 0;
};

// What MAGMA takes and gives (nn/magma/magma_runner.h's MagmaInput and
// MagmaResult, repeated here so that this layer builds without torch).
struct MergeInput {
  int num_refs = 0, num_new = 0;
  std::vector<float> ref_pts, src_pts, vggt_tokens, pose_tokens, salad_tokens;
};
struct MergeOutput {
  std::vector<float> pts3d, conf, pose_enc;  // [V, res, res, 3], [V, res, res], [V, 9]
};

// One view's inputs to a merge: points (the primary reference's frame for a
// reference, the camera frame for a new view) with the pixels that count, and
// its tokens.
struct MergeView {
  const std::vector<Eigen::Vector3f>* points = nullptr;
  const std::vector<bool>* valid = nullptr;
  const std::vector<float>* vggt_tokens = nullptr;
  const std::vector<float>* pose_tokens = nullptr;
  const std::vector<float>* salad_tokens = nullptr;
};
// recon.py's preparation of a merge: the references' valid points divided by
// their multi-view scale (returned), each new view's valid points by its own
// scale, invalid pixels 0; tokens references first.
double PrepareMergeInput(const std::vector<MergeView>& refs, const std::vector<MergeView>& news, MergeInput* out);
// The same for two groups predicted on their own (training merges, the
// inter-agent MAGMA merge): the references' window frame is the primary
// reference's (its first frame), their pixels the top ref_keep_ratio of
// confidence; a new view's pixels those above depth_conf_thres with a finite
// point (returned in new_valid when given).
double PrepareWindowMerge(const std::vector<FrameFeatures>& refs, const std::vector<FrameFeatures>& news,
                          double ref_keep_ratio, double depth_conf_thres, MergeInput* out,
                          std::vector<std::vector<bool>>* new_valid = nullptr);

class Merger {
 public:
  virtual ~Merger() = default;
  virtual MergeOutput Merge(const MergeInput& input) = 0;
};

// recon.py's CFG.
struct OfficialOptions {
  int res = 224;  // L2W_RES (the merger's map size)
  double depth_conf_thres = 1.5;
  int win_len = 10, win_stride = 7;
  std::vector<int> keyframe_ids = {0, 4};
  ReferenceOptions references;
  double ref_keep_ratio = 0.9;
  double l2w_conf_thres = 3.0;
  PlacementOptions placement;
  RansacSim3Options ransac;
  int loop_min_gap = 60;
  double ply_keep_ratio = 0.95;
  int num_points = 2000000;
  std::uint64_t seed = 42;
  // Called after each window (window, number of windows).
  std::function<void(int, int)> progress;

  // Throws magist3r::Error naming the bad field.
  void Check() const;
};

struct OfficialFrame {
  Eigen::Matrix4d global_from_cam = Eigen::Matrix4d::Identity();
  std::vector<Eigen::Vector3f> points;  // global frame
  std::vector<float> conf;
  std::vector<bool> valid;
  double score = 0;
  int window = 0;
};

// What happened to one window (a line of the run's report).
struct WindowReport {
  int window = 0;
  std::vector<int> frames;
  std::vector<int> references;  // primary first (empty for window 0)
  double top_similarity = 0;
  std::string placement;        // "first", "l2w", "anchor", "perframe"
  std::string reason;
  double inlier_ratio = 0, inlier_conf = 0;
  bool has_anchor = false;
  double anchor_rel_residual = 0;
  bool loop = false;  // a loop edge to the primary reference's window
};

struct OfficialResult {
  std::map<int, OfficialFrame> frames;  // by frame index
  std::vector<WindowReport> windows;
  std::vector<Sim3d> nodes;             // global_from_window, after the pose graph
  std::string pose_graph_report;
  int num_anchor_edges = 0, num_loop_edges = 0;
  // Counts of the placements ("l2w", "anchor", "perframe").
  std::map<std::string, int> placements;
  // Each frame's colours at res x res (the first time it was seen, as
  // recon.py's frame_rgb), for the cloud.
  std::map<int, std::vector<std::uint8_t>> rgb;
};

// `frames`: the selected frame indices, in order (at least 2).
OfficialResult Reconstruct(const std::vector<int>& frames, FeatureSource& source, Merger& merger,
                           const OfficialOptions& options);

// recon.py's select_frames and covisibility (CFG overlap_*, depth_conf_thres).
struct FrameSelectionOptions {
  double overlap_thres = 0.90;
  int overlap_min_gap = 8, overlap_max_gap = 40, overlap_coarse_step = 4;
  double depth_conf_thres = 1.5;
  int res = 224;
};

// The share of frame a's confident points (depth confidence above the
// threshold, at least 50 of them) that frame b sees at the depth it predicts
// itself (within 10 %), each pair predicted on its own: a forward pass over
// (a, b_k) per k.
std::vector<double> Covisibility(FeatureSource& source, int a, const std::vector<int>& bs,
                                 const FrameSelectionOptions& options);

// recon.py's select_frames: from the last selected frame, the farthest frame
// (at most overlap_max_gap ahead, coarse steps then one by one) whose
// covisibility stays >= overlap_thres, but at least overlap_min_gap ahead;
// until the last frame. `pairs` (optional) counts the pair predictions.
std::vector<int> SelectFrames(int num_frames, FeatureSource& source, const FrameSelectionOptions& options,
                              int* pairs = nullptr);

// recon.py's save(): per frame the valid finite points above the
// (1 - ply_keep_ratio) confidence quantile, at most num_points / frames of
// them (drawn with the seed), with their colours (result.rgb; grey where a
// frame has none).
void SampleCloud(const OfficialResult& result, const OfficialOptions& options, std::vector<Eigen::Vector3f>* points,
                 std::vector<Eigen::Matrix<std::uint8_t, 3, 1>>* colors);

// VGGT's pose encoding [T, quaternion xyzw, fov_h, fov_w] -> camera_from_world 4x4.
Eigen::Matrix4d ExtrinsicFromPoseEncoding(const float* pose_enc);

}  // namespace magist3r::official
