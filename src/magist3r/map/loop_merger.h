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
#pragma once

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

enum class MergeStrategy { kPoints, kRicp, kJoint };

// "points", "ricp" or "joint"; anything else is an error naming --merge.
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
  Sim3d query_from_candidate;
  Eigen::Matrix<double, 7, 7> information = Eigen::Matrix<double, 7, 7>::Zero();
};

// Work a merger did, for the server's report.
struct LoopMergerStats {
  int joint_windows = 0;      // joint predictions requested
  double joint_seconds = 0;   // of which in the point-map source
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

  void Check() const;
};

class LoopMerger {
 public:
  virtual ~LoopMerger() = default;
  virtual MergeStrategy strategy() const = 0;
  // Called from the server thread only.
  virtual LoopMergeResult Merge(const LoopMergeInput& input) = 0;
  virtual LoopMergerStats stats() const { return {}; }
};

// `joint` answers joint-window requests; required for kJoint.
std::unique_ptr<LoopMerger> CreateLoopMerger(MergeStrategy strategy, const LoopMergerOptions& options,
                                             JointPredictor joint = nullptr);

// The strategies (each in its own file).
std::unique_ptr<LoopMerger> CreatePointsMerger();
std::unique_ptr<LoopMerger> CreateRicpMerger(const LoopMergerOptions& options);
std::unique_ptr<LoopMerger> CreateJointMerger(const LoopMergerOptions& options, JointPredictor joint);

}  // namespace magist3r
