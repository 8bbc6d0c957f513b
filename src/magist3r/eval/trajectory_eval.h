// Trajectory metrics: association of estimated and ground-truth poses,
// alignment (SE(3) or Sim(3), Umeyama on camera positions as `evo_ape -a` /
// `-as` do), absolute trajectory error (ATE) per agent and for all agents
// jointly under one alignment, and relative pose error (RPE).
//
// Poses are `world_from_cam` (TUM convention). The alignment is
// `gt_from_est`: it maps the estimate's world frame into the ground truth's.
// Library values are in metres and degrees; reports convert to cm.
#pragma once

#include <string>
#include <utility>
#include <vector>

#include "magist3r/geometry/rigid3d.h"
#include "magist3r/geometry/sim3d.h"
#include "magist3r/io/trajectory.h"

namespace magist3r {

enum class AlignmentMode { kNone, kSe3, kSim3 };
// "none", "se3" or "sim3"; throws magist3r::Error naming `what` (e.g.
// "--align") and the accepted values otherwise.
AlignmentMode ParseAlignmentMode(const std::string& name, const std::string& what = "alignment");
std::string ToString(AlignmentMode mode);

enum class AssociationMode {
  // Nearest timestamp within max_time_difference, one-to-one (closest pairs
  // first, as TUM's associate.py).
  kTimestamp,
  // The timestamp column on both sides holds a frame index (an integer);
  // poses with the same index are paired.
  kFrameIndex,
};
// "timestamp" or "index"; throws naming `what` otherwise.
AssociationMode ParseAssociationMode(const std::string& name,
                                     const std::string& what = "association");
std::string ToString(AssociationMode mode);

struct AssociationOptions {
  AssociationMode mode = AssociationMode::kTimestamp;
  // Largest |t_est - t_gt| (seconds) for a timestamp match; > 0.
  double max_time_difference = 0.02;
  // Fewest associated poses accepted per agent (>= 3: an alignment needs 3).
  int min_associated = 3;

  void Check() const;
};

// Index pairs (est, gt), sorted by est index. Timestamp mode needs no sorted
// input. Frame-index mode throws if an estimated timestamp is not an integer
// (naming `est_source` and the pose).
std::vector<std::pair<int, int>> AssociatePoses(const Trajectory& est, const Trajectory& gt,
                                                const AssociationOptions& options,
                                                const std::string& est_source = "estimate");

// One agent's associated poses: est[i] and gt[i] are the same instant.
struct AssociatedTrajectory {
  std::string agent;
  std::vector<double> timestamps;  // of the estimate
  std::vector<Rigid3d> est;        // world_from_cam, estimate's world
  std::vector<Rigid3d> gt;         // world_from_cam, ground-truth world

  int size() const { return static_cast<int>(est.size()); }
};

// Associates and throws magist3r::Error naming `est_source` and the agent when
// either trajectory is empty or fewer than options.min_associated poses match.
AssociatedTrajectory AssociateTrajectories(const std::string& agent, const Trajectory& est,
                                           const Trajectory& gt,
                                           const AssociationOptions& options,
                                           const std::string& est_source);

// One alignment `gt_from_est` for all the given trajectories together
// (Umeyama on the camera positions; identity for kNone). Throws if the
// positions are degenerate (e.g. all on a line) for the chosen mode.
Sim3d AlignTrajectories(const std::vector<AssociatedTrajectory>& trajectories, AlignmentMode mode);

// Applies an alignment to a camera pose: the rotation turns, the centre moves
// (and is scaled); the camera frame itself stays rigid.
Rigid3d AlignPose(const Sim3d& gt_from_est, const Rigid3d& est_world_from_cam);

struct ErrorStats {
  int count = 0;
  double rmse = 0, mean = 0, median = 0, std = 0, min = 0, max = 0;
};
// Statistics of `values` (all zero for an empty list). std is the population
// standard deviation.
ErrorStats ComputeStats(const std::vector<double>& values);

// |gt_i.translation - gt_from_est * est_i.translation| per pose, metres.
std::vector<double> AbsolutePositionErrors(const AssociatedTrajectory& trajectory,
                                           const Sim3d& gt_from_est);

struct RelativePoseErrors {
  std::vector<double> translation;  // metres
  std::vector<double> rotation_deg;
};
// For each pair (i, i + delta) of associated poses (delta counts associated
// poses, not source frames): E = (gt_i^-1 gt_j)^-1 (est'_i^-1 est'_j) with
// est' = AlignPose(gt_from_est, est); errors |t(E)| and angle(E).
RelativePoseErrors ComputeRelativePoseErrors(const AssociatedTrajectory& trajectory,
                                             const Sim3d& gt_from_est, int delta);

struct TrajectoryEvalOptions {
  AlignmentMode alignment = AlignmentMode::kSim3;
  // RPE step in associated poses (>= 1).
  int rpe_delta = 1;

  void Check() const;
};

struct AgentTrajectoryMetrics {
  std::string agent;
  int num_poses = 0;
  // This agent aligned on its own.
  Sim3d gt_from_est;
  ErrorStats ate;
  // This agent under the joint alignment of all agents.
  ErrorStats ate_joint;
  std::vector<double> errors_joint;  // per associated pose, metres
  // RPE under the agent's own alignment (empty stats if fewer than
  // rpe_delta + 1 poses).
  ErrorStats rpe_translation;
  ErrorStats rpe_rotation_deg;
};

struct TrajectoryMetrics {
  AlignmentMode alignment = AlignmentMode::kSim3;
  int rpe_delta = 1;
  Sim3d joint_gt_from_est;
  // All poses of all agents under the joint alignment: the multi-agent
  // number (agents must agree with each other, not only with themselves).
  ErrorStats ate_joint;
  std::vector<AgentTrajectoryMetrics> agents;
};

TrajectoryMetrics EvaluateTrajectories(const std::vector<AssociatedTrajectory>& trajectories,
                                       const TrajectoryEvalOptions& options);

}  // namespace magist3r
