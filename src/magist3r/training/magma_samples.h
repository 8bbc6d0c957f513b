// Training merges for MAGMA (nn/magma/magma_trainer.h) from a sequence with
// ground-truth depth and poses: our generated scenes, or any dataset reader.
//
// The paper's regimes (section 4, "Implementation Details", and the ablation
// "MAGMA trained single agent"):
// - multi-agent: the sequence is split into two trajectories, A = the frames
//   of even index from the first frame on, B = the frames of odd index from
//   the last one backwards (every 2nd frame, starting at the first and the
//   last frames; the two never share a frame). References come from A, the
//   new views are a window of B;
// - single-agent: A alone; the new views are a window of A, references the
//   other frames of A.
// A sample: a window of num_new consecutive frames of the registering
// trajectory, and as references the num_refs frames of A that see most of
// what the window sees (ground-truth co-visibility: the share of the window's
// pixels that project into the frame at the depth it measures there; the
// tiny random SALAD that magma-tiny trains with cannot retrieve, so retrieval
// is replaced by its ideal), best first (the primary reference). Windows
// whose best reference sees less than min_covisibility are drawn again.
//
// Inputs are prepared as official/reconstructor.cc prepares a merge: the
// references predicted together (one window whose frame is the primary
// reference), masked to their top ref_keep_ratio of confidence and divided by
// their multi-view scale; the new views' camera-frame points masked by
// depth_conf_thres, each divided by its own scale; tokens of each group's
// frames. Ground truth at the same pixels (the centre square sampled at res,
// nearest pixel, as PointMapFeatureSource samples the predictions).
#pragma once

#include <cstdint>
#include <functional>
#include <random>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "magist3r/io/dataset.h"
#include "magist3r/nn/magma/magma_trainer.h"
#include "magist3r/official/reconstructor.h"

namespace magist3r::training {

enum class MagmaRegime { kMultiAgent, kSingleAgent };
// "multi-agent" / "single-agent"; throws naming `what` and the regimes otherwise.
MagmaRegime ParseMagmaRegime(const std::string& name, const std::string& what = "--regime");
const char* MagmaRegimeName(MagmaRegime regime);

struct MagmaSampleOptions {
  MagmaRegime regime = MagmaRegime::kMultiAgent;
  int num_refs = 10, num_new = 10;  // the paper's N and m
  int res = 224;                    // MAGMA's l2w_res
  double min_covisibility = 0.2;
  double ref_keep_ratio = official::OfficialOptions{}.ref_keep_ratio;
  double depth_conf_thres = official::OfficialOptions{}.depth_conf_thres;
  int max_draws = 50;  // windows drawn per sample before giving up

  // Throws magist3r::Error naming the bad option.
  void Check() const;
};

// The two trajectories of a sequence of num_frames frames (B empty for single-agent).
struct TrajectorySplit {
  std::vector<int> a, b;
};
TrajectorySplit SplitTrajectory(int num_frames, MagmaRegime regime);

// Ground truth of every frame at res x res (centre square, nearest pixel).
class SequenceGroundTruth {
 public:
  // Throws magist3r::Error naming the sequence's file when a depth map is
  // missing or unreadable, or when no frame has a pose. Frames without a
  // ground-truth pose (ScanNet's -inf poses) are kept out of every merge.
  SequenceGroundTruth(const AgentSequence& sequence, int res);
  bool has_pose(int frame) const { return has_pose_[frame]; }
  int res() const { return res_; }
  int num_frames() const { return static_cast<int>(c2w_.size()); }
  const Eigen::Matrix4d& c2w(int frame) const { return c2w_[frame]; }
  const Eigen::Matrix3d& intrinsics() const { return k_; }
  // Camera-frame points (NaN where the depth is invalid).
  const std::vector<Eigen::Vector3f>& cam_points(int frame) const { return cam_[frame]; }
  // The share of frame f's valid pixels (every 4th row and column) that frame
  // c sees at the depth it measures (within 5 %).
  double Covisibility(int f, int c) const;

 private:
  int res_;
  Eigen::Matrix3d k_;
  std::vector<Eigen::Matrix4d> c2w_;
  std::vector<bool> has_pose_;
  std::vector<std::vector<Eigen::Vector3f>> cam_;
};

// Draws `count` samples of one sequence (`source` predicts its frames).
// Returns fewer when the sequence has no window with enough co-visible
// references in max_draws draws. `progress` (if set) is called per sample.
std::vector<MagmaTrainSample> MakeMagmaSamples(const AgentSequence& sequence, const SequenceGroundTruth& gt,
                                               official::FeatureSource& source, const MagmaSampleOptions& options,
                                               int count, std::uint64_t seed,
                                               const std::function<void()>& progress = {});

// How well MAGMA's points (pts3d, [V,res,res,3]) place the sample's new
// views, per new view: the Sim(3) from its input camera-frame points to
// MAGMA's points (Umeyama over its valid pixels) against the ground-truth
// pose: rotation error in degrees, and the error of the camera centre
// relative to the mean distance of the ground-truth points (MAGMA's
// points scaled to the ground truth first, by the ratio of mean distances).
struct NewViewErrors {
  std::vector<double> rotation_deg, centre_rel;
};
NewViewErrors MagmaNewViewErrors(const MagmaTrainSample& sample, const std::vector<float>& pts3d);

}  // namespace magist3r::training
