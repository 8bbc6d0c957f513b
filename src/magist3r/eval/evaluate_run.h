// Evaluation of a whole run against a ground-truth dataset, as done by
// `magist3r eval`:
//   RUN_DIR/<agent>.tum     one estimated trajectory per ground-truth agent
//                           (TUM format, world_from_cam)
//   RUN_DIR/map.ply or RUN_DIR/global.ply   the reconstructed cloud
//   RUN_DIR/run.json        optional; with a map server section that lists
//                           each submap's keyframe ("server.keyframes"), the
//                           accepted loops are scored against ground-truth
//                           view overlap (loop precision and recall)
// Every ground-truth agent is scored (or every agent of `agents`):
//  - the agents whose RUN_DIR/<agent>.tum lies in the world frame (run.json's
//    agents.<a>.in_world, true without run.json) are aligned jointly (one
//    gt_from_est for all of them) and give the joint ATE; the cloud is moved
//    by the same alignment before the reconstruction metrics;
//  - coverage: per agent the share of its evaluated frames (run.json's
//    agents.<a>.frames_used: every window frame, once) that the run places in
//    the world frame; an agent without a world trajectory (never linked, file
//    missing or unreadable) has coverage 0 and a warning, never a silent drop;
//    the team's coverage is over the frames of all agents together;
//  - the linkable bound: the agents joined to the world agent (the dataset's
//    first agent, agent_0) through co-visible frames in the ground truth, read
//    from DATASET/overlap.json's covisibility.graph.linked_to_first (written
//    by `magist3r simulate`, see synthetic/covisibility.h); the bound is the
//    share of the team's evaluated frames that belong to linkable agents (no
//    run can link more from co-visibility alone), and coverage is also given
//    relative to it. Without that file (or section) the bound is unknown and
//    said so, never guessed;
//  - parts left apart (<agent>.componentK.tum across agents,
//    <agent>.segmentK.tum, an <agent>.tum outside the world frame) are scored
//    each with its own alignment as extra rows, never as the headline.
// The ground-truth cloud is the same for every evaluation of a dataset:
// DATASET/gt_points.ply (written by `magist3r simulate`), else the
// ground-truth depth of every agent, whichever agents are scored.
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
#include "magist3r/eval/loop_evaluation.h"

namespace magist3r {

struct EvalOptions {
  // Agents to score: empty means every ground-truth agent; otherwise only
  // these (each must be a ground-truth agent). The ground-truth cloud covers
  // every agent either way.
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

// How much of one agent the run places in the world frame.
struct AgentCoverage {
  std::string agent;
  int evaluated_frames = 0;  // the denominator (see frames_origin)
  int covered_frames = 0;    // poses of the world trajectory matched to ground truth
  double coverage = 0;       // covered / evaluated, in [0, 1]
  // "run.json frames_used", "the agent's trajectory files" or "ground-truth
  // frames" (no run.json and no trajectory at all).
  std::string frames_origin;
  // "" when in the world frame; otherwise why not ("never linked to the world
  // frame", "missing trajectory FILE", the error reading it, ...).
  std::string note;
  // Joined to the world agent through co-visible frames in the ground truth
  // (meaningful only when EvalResult::linkable.known).
  bool linkable = false;
};

// The agents a run could place in the world frame at best: those joined to
// the world agent through co-visible ground-truth frames.
struct LinkableBound {
  bool known = false;
  std::string source;  // the overlap.json read ("" when unknown)
  std::string note;    // why unknown ("" when known)
  std::string world_agent;                  // the dataset's first agent
  std::vector<std::string> linkable_agents;  // scored agents in the world agent's component
  int linkable_frames = 0;  // evaluated frames of the linkable scored agents
  double bound = 0;         // linkable_frames / team evaluated frames
  // Team coverage relative to the bound: covered frames / linkable_frames
  // (above 1 when the run places agents the ground truth cannot link).
  double coverage_of_bound = 0;
};

// A part of the run outside the world frame, scored with its own alignment.
struct PartMetrics {
  std::string label;                // "component 1", "agent_1 segment 2", ...
  std::vector<std::string> agents;  // agents with poses in it
  std::vector<std::string> files;
  int num_poses = 0;
  Sim3d gt_from_est;
  ErrorStats ate;
};

struct EvalResult {
  std::string gt_path;
  std::string run_dir;
  EvalOptions options;
  // The joint metrics of the agents in the world frame (trajectory.agents:
  // those only); has_world_trajectories is false when no agent is.
  TrajectoryMetrics trajectory;
  bool has_world_trajectories = false;
  // One entry per scored agent, in ground-truth order.
  std::vector<AgentCoverage> coverage;
  int team_evaluated_frames = 0, team_covered_frames = 0;
  double team_coverage = 0;
  LinkableBound linkable;
  std::vector<PartMetrics> parts;
  std::vector<AgentPlotData> plots;
  std::optional<ReconstructionMetrics> reconstruction;
  std::string est_cloud_path;  // the PLY used ("" without reconstruction)
  std::string gt_cloud_origin;  // "DATASET/gt_points.ply" or "depth (...)"
  // Median distance between neighbouring ground-truth points (a sample), and
  // a warning when the F-score threshold is not well above it.
  double gt_cloud_spacing = 0;
  std::string gt_cloud_note;
  // Accepted loops of the map server against ground-truth view overlap: all
  // loops (intra- and inter-agent) and the inter-agent ones alone. nullopt
  // when not evaluated: no run.json, no server section or no server.keyframes
  // (e.g. runs with --no-fusion), or a keyframe without ground truth.
  std::optional<LoopEvaluation> loops;
  std::optional<LoopEvaluation> inter_agent_loops;
  // The inter-agent loops again, a pair of submaps being a true loop when any
  // of their windows' first, key and last frames overlap (run.json's
  // server.window_ends): loops verified on views other than the keyframes
  // (--loop-views) are true here and may be false above. nullopt without
  // window ends.
  std::optional<LoopEvaluation> inter_agent_window_loops;
  std::string loops_note;  // why loops were not evaluated ("" when they were)
};

// The keyframes and accepted loops of RUN_DIR/run.json's server section.
struct RunLoops {
  std::map<std::string, std::vector<int>> keyframes;  // agent -> frame of submap s
  // agent -> first and last frame of submap s's window (server.window_ends;
  // empty for runs that did not write it).
  std::map<std::string, std::vector<std::pair<int, int>>> window_ends;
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

// One line for the terminal: "joint ATE X cm over A of N agents, coverage
// C % (covered/evaluated frames), linkable bound B % (L of N agents), C/B %
// of the bound" (or "linkable bound unknown") plus the agents left out.
std::string CoverageSummaryLine(const EvalResult& result);

// The linkable bound of `coverage` (the scored agents, in ground-truth order)
// for dataset folder `dataset_root` whose first agent is `world_agent`:
// unknown without DATASET/overlap.json or its covisibility.graph. Throws
// magist3r::Error naming the file for invalid JSON or a malformed graph.
LinkableBound ComputeLinkableBound(const std::string& dataset_root, const std::string& world_agent,
                                   std::vector<AgentCoverage>* coverage, int team_covered_frames);

// Loads the run, evaluates, and returns everything the reports need. An agent
// whose trajectory is missing, empty, unreadable or matches too few
// ground-truth poses is uncovered (a warning naming the file). Throws
// magist3r::Error naming the file or option for a missing run folder, an
// unknown agent in `agents`, a missing cloud (when some agent is in the world
// frame and the reconstruction is evaluated), a dataset without ground truth,
// and for a malformed run.json (see ReadRunLoops) or one whose keyframes the
// dataset does not have.
EvalResult EvaluateRun(const Dataset& gt, const std::string& run_dir, const EvalOptions& options);

}  // namespace magist3r
