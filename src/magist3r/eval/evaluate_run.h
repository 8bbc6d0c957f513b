// Evaluation of a whole run against a ground-truth dataset, as done by
// `magist3r eval`:
//   RUN_DIR/<agent>.tum     one estimated trajectory per ground-truth agent
//                           (TUM format, world_from_cam)
//   RUN_DIR/map.ply or RUN_DIR/global.ply   the reconstructed cloud
//   RUN_DIR/run.json        optional; with a map server section that lists
//                           each submap's keyframe ("server.keyframes"), the
//                           accepted loops are scored against ground-truth
//                           view overlap (loop precision and recall)
// Trajectories are aligned jointly (one gt_from_est for all agents) and the
// cloud is moved by the same alignment before the reconstruction metrics.
#pragma once

#include <map>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "magist3r/eval/gt_cloud.h"
#include "magist3r/eval/reconstruction_eval.h"
#include "magist3r/eval/trajectory_eval.h"
#include "magist3r/io/dataset.h"
#include "magist3r/io/trajectory.h"
#include "magist3r/loop/loop_evaluation.h"

namespace magist3r {

struct EvalOptions {
  // Agents to evaluate: empty means every ground-truth agent (then a missing
  // trajectory is an error); otherwise only these, and a GT cloud built from
  // depth uses only these agents (DATASET/gt_points.ply covers all agents and
  // is then not used).
  std::vector<std::string> agents;
  AssociationOptions association;
  TrajectoryEvalOptions trajectory;
  // Whether to evaluate the reconstructed cloud at all.
  bool evaluate_reconstruction = true;
  // Where the ground-truth cloud comes from: "auto" (DATASET/gt_points.ply if
  // present, else depth), "depth" (always from depth + poses), "ply" (must be
  // DATASET/gt_points.ply).
  std::string gt_cloud_source = "auto";
  GroundTruthCloudOptions gt_cloud;
  ReconstructionOptions reconstruction;
  // Voxel size (metres) for downsampling the estimated cloud before the
  // metrics, after alignment (0: use it as it is).
  double est_voxel_size = 0;
  // Whether to score the run's accepted loops (needs RUN_DIR/run.json with
  // server.keyframes), and how; inter_agent_only is set per evaluation.
  bool evaluate_loops = true;
  LoopEvaluationOptions loops;

  void Check() const;
};

// The ground-truth trajectory of one agent: every frame with a ground-truth
// pose, timestamped by AgentSequence::Timestamp (timestamp mode) or by the
// frame index (frame-index mode).
Trajectory GroundTruthTrajectory(const AgentSequence& agent, AssociationMode mode);

struct AgentPlotData {
  std::string agent;
  std::vector<double> timestamps;
  std::vector<Eigen::Vector3d> gt_positions;
  std::vector<Eigen::Vector3d> est_positions;  // under the joint alignment
  std::vector<double> errors;                  // metres, joint alignment
};

struct EvalResult {
  std::string gt_path;
  std::string run_dir;
  EvalOptions options;
  TrajectoryMetrics trajectory;
  std::vector<AgentPlotData> plots;
  std::optional<ReconstructionMetrics> reconstruction;
  std::string est_cloud_path;  // the PLY used ("" without reconstruction)
  std::string gt_cloud_origin;  // "DATASET/gt_points.ply" or "depth (...)"
  // Accepted loops of the map server against ground-truth view overlap: all
  // loops (intra- and inter-agent) and the inter-agent ones alone. nullopt
  // when not evaluated: no run.json, no server section or no server.keyframes
  // (e.g. runs with --no-fusion), or a keyframe without ground truth.
  std::optional<LoopEvaluation> loops;
  std::optional<LoopEvaluation> inter_agent_loops;
  std::string loops_note;  // why loops were not evaluated ("" when they were)
};

// The keyframes and accepted loops of RUN_DIR/run.json's server section.
struct RunLoops {
  std::map<std::string, std::vector<int>> keyframes;  // agent -> frame of submap s
  std::vector<LoopPair> accepted;
};
// Reads them; nullopt when run.json or its server.keyframes is absent. Throws
// magist3r::Error naming the file for invalid JSON or malformed keyframes or
// loops.
std::optional<RunLoops> ReadRunLoops(const std::string& run_dir);

// The trajectory file expected for `agent`: RUN_DIR/<agent>.tum.
std::string AgentTrajectoryPath(const std::string& run_dir, const std::string& agent);
// RUN_DIR/map.ply if it exists, else RUN_DIR/global.ply if it exists; throws
// magist3r::Error naming both otherwise.
std::string FindRunCloud(const std::string& run_dir);

// Loads the run, evaluates, and returns everything the reports need. Throws
// magist3r::Error naming the file or option for a missing run folder, a
// missing or empty agent trajectory, too few associated poses, a missing
// cloud, or a dataset without ground truth, and for a malformed run.json
// (see ReadRunLoops) or one whose keyframes the dataset does not have.
EvalResult EvaluateRun(const Dataset& gt, const std::string& run_dir, const EvalOptions& options);

}  // namespace magist3r
