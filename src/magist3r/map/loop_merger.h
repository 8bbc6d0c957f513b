// Loop merge strategies: how the map server turns a verified loop between two
// submaps into a pose-graph edge (a Sim(3) with a 7x7 information matrix).
// One interface, one file per strategy, one factory; the strategy is parsed
// from its name once, at the edge (option --merge).
//   points  the loop verification's own estimate from the verified 3D-3D
//           feature matches (RANSAC + IRLS), no further work
//   ricp    FPFH RANSAC + ICP between the two submaps' clouds
//   joint   the point-map source run once more on frames of both submaps;
//           each side is aligned to that joint prediction through its
//           keyframe (MAGiSt3R's "joint" merge)
//   magma   MAGMA (MAGiSt3R's learned merger, section 3.3) registers frames
//           of the candidate's submap against frames of the query's: each
//           group predicted by the point-map source, MAGMA's points of the new
//           views in the references' frame, RANSAC Sim(3) (the official
//           gates), each side aligned to its group through its keyframe
#pragma once

#include <functional>
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "magist3r/alignment/submap_aligner.h"
#include "magist3r/frontend/submap.h"
#include "magist3r/geometry/sim3d.h"
#include "magist3r/loop/loop_verification.h"
#include "magist3r/map/messages.h"

namespace magist3r {

enum class MergeStrategy { kPoints, kRicp, kJoint, kMagma };

// "points", "ricp", "joint" or "magma"; anything else is an error naming --merge.
MergeStrategy ParseMergeStrategy(const std::string& name);
std::string MergeStrategyName(MergeStrategy strategy);

struct LoopMergeInput {
  const Submap* query = nullptr;
  const Submap* candidate = nullptr;
  const LoopVerification* verification = nullptr;  // verified
};

struct LoopMergeResult {
  bool success = false;
  std::string failure;  // why not, prefixed with the strategy's name
  // Succeeded on another strategy's estimate (joint_fallback_points): why
  // the strategy's own failed.
  std::string fallback;
  Sim3d query_from_candidate;
  Eigen::Matrix<double, 7, 7> information = Eigen::Matrix<double, 7, 7>::Zero();
};

// Work a merger did, for the server's report.
struct LoopMergerStats {
  int joint_windows = 0;      // joint predictions requested
  int joint_fallbacks = 0;    // joint estimates replaced by `points` (joint_fallback_points)
  double joint_seconds = 0;   // of which in the point-map source
  int magma_merges = 0;       // MAGMA registrations requested
  double magma_seconds = 0;   // in the networks (sources, backbones, MAGMA)
};

struct LoopMergerOptions {
  AlignerOptions aligner;
  // joint: frames per side in the joint window (the keyframe and the nearest
  // frames of its submap; only the keyframes are aligned, the others give
  // the network context).
  int joint_frames_per_side = 2;
  // joint: refuse an estimate that disagrees with the verified feature
  // matches by more than these (rotation, log scale, distance where each
  // puts the candidate's keyframe camera relative to the query's median
  // depth). A network given two places that only look alike still returns
  // a pose.
  bool joint_check_features = true;
  double joint_max_rotation_deg = 5.0;
  double joint_max_scale_ratio = 0.1;
  double joint_max_translation_relative = 0.3;
  // joint: where the joint estimate fails (the joint window could not be
  // predicted, a side could not be aligned to it, or it disagrees with the
  // feature matches), use the `points` estimate (the verified feature
  // matches' own) instead of refusing the loop. The joint windows' poses are
  // only as good as the frames' shared view: where it is small the joint
  // estimate fails the feature check and the loop is lost, though its
  // features were verified. On since 2026-12-25 (the paper's joint merge is
  // false): on the tuning split's full tier (joint ATE / coverage) the
  // apartment, scene seeds 6-10, 13.13 cm / 72.6 % -> 12.35 cm / 80.4 %
  // (points: 13.32 cm / 80.9 %), the office, scene seeds 1-2, 12.22 ->
  // 12.02 cm at 99.9 % (points: 14.83 cm); docs/benchmarks.md, "The joint
  // merge with the points fallback".
  bool joint_fallback_points = true;
  // ... except where the joint estimate is more than this many degrees from
  // the feature matches' (the loop then fails as without the fallback): a
  // joint window that turns one side by tens of degrees, or round, against
  // its verified matches does not see the two frames as one place. On the
  // tuning split's full tier the fallbacks' disagreements were below 30
  // degrees but for 11 of 389 (1 at 30-60, 10 at 60 or more).
  double joint_fallback_max_rotation_deg = 30.0;
  // magma: frames per group (the query's and the candidate's keyframe and
  // their nearest frames; the paper's N = 10), the official gates on MAGMA's
  // registration (recon.py's min inlier ratio and mean inlier confidence), and
  // the same check against the feature matches as joint (joint_check_features
  // and its limits).
  int magma_refs = 10;
  int magma_views = 10;
  double magma_min_inlier_ratio = 0.25;
  double magma_min_inlier_conf = 3.0;

  void Check() const;
};

// What `magma` asks of the networks: two groups of frames, each predicted on
// its own by the point-map source (its window frame is its first camera).
struct MagmaMergeRequest {
  JointWindowRequest references;  // the query's keyframe first
  JointWindowRequest new_views;   // the candidate's keyframe first
};
struct MagmaMergePrediction {
  WindowPrediction references, new_views;  // one frame per requested frame, in order
  // MAGMA's registration of the new views, per pixel it kept (at MAGMA's
  // resolution): the point in new_views' window frame (source), MAGMA's point
  // in references' window frame (target) and MAGMA's confidence.
  std::vector<Eigen::Vector3d> source, target;
  std::vector<double> confidence;
};
using MagmaPredictor = std::function<MagmaMergePrediction(const MagmaMergeRequest&)>;

// Shared by the strategies that re-predict frames (joint, magma).
// The keyframe and the frames of `submap` nearest to it, up to `count`.
std::vector<int> FramesNearKeyframe(const Submap& submap, int count);
// Frame `i` of a prediction as a one-frame submap (frame id `frame`).
Submap OneFrameSubmap(const WindowPrediction& prediction, std::size_t i, int frame);
// The covariance of an estimate with this information (pseudo-inverse).
Eigen::Matrix<double, 7, 7> CovarianceOf(const Eigen::Matrix<double, 7, 7>& information);
// "" when `estimate` agrees with the verified feature matches within the
// joint_* limits, else why not (prefixed with `strategy`).
// `rotation_deg` (if given): the rotation between the two estimates.
std::string FeatureDisagreement(const Sim3d& estimate, const LoopMergeInput& input, const LoopMergerOptions& options,
                                const std::string& strategy, double* rotation_deg = nullptr);

class LoopMerger {
 public:
  virtual ~LoopMerger() = default;
  virtual MergeStrategy strategy() const = 0;
  // Called from the server thread only.
  virtual LoopMergeResult Merge(const LoopMergeInput& input) = 0;
  virtual LoopMergerStats stats() const { return {}; }
};

// `joint` answers joint-window requests; required for kJoint.
// `magma` answers MAGMA merge requests; required for kMagma.
std::unique_ptr<LoopMerger> CreateLoopMerger(MergeStrategy strategy, const LoopMergerOptions& options,
                                             JointPredictor joint = nullptr, MagmaPredictor magma = nullptr);

// The strategies (each in its own file).
std::unique_ptr<LoopMerger> CreatePointsMerger();
std::unique_ptr<LoopMerger> CreateRicpMerger(const LoopMergerOptions& options);
std::unique_ptr<LoopMerger> CreateJointMerger(const LoopMergerOptions& options, JointPredictor joint);
std::unique_ptr<LoopMerger> CreateMagmaMerger(const LoopMergerOptions& options, MagmaPredictor magma);

}  // namespace magist3r
