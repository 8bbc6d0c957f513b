#include "magist3r/eval/trajectory_eval.h"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <unordered_map>

#include "magist3r/geometry/umeyama.h"
#include "magist3r/util/check.h"
#include "magist3r/util/strings.h"

namespace magist3r {

AlignmentMode ParseAlignmentMode(const std::string& name, const std::string& what) {
  const std::string s = ToLower(Trim(name));
  if (s == "sim3") return AlignmentMode::kSim3;
  if (s == "se3") return AlignmentMode::kSe3;
  if (s == "none") return AlignmentMode::kNone;
  ThrowError(what, ": unknown alignment '", name, "' (expected sim3, se3 or none)");
}

std::string ToString(AlignmentMode mode) {
  switch (mode) {
    case AlignmentMode::kSim3: return "sim3";
    case AlignmentMode::kSe3: return "se3";
    case AlignmentMode::kNone: return "none";
  }
  return "?";
}

AssociationMode ParseAssociationMode(const std::string& name, const std::string& what) {
  const std::string s = ToLower(Trim(name));
  if (s == "timestamp") return AssociationMode::kTimestamp;
  if (s == "index") return AssociationMode::kFrameIndex;
  ThrowError(what, ": unknown association '", name, "' (expected timestamp or index)");
}

std::string ToString(AssociationMode mode) {
  return mode == AssociationMode::kTimestamp ? "timestamp" : "index";
}

void AssociationOptions::Check() const {
  MAGIST3R_REQUIRE(std::isfinite(max_time_difference) && max_time_difference > 0,
                   "--max-dt must be positive, got ",
                   max_time_difference);
  MAGIST3R_REQUIRE(min_associated >= 3, "AssociationOptions.min_associated must be >= 3, got ",
                   min_associated);
}

void TrajectoryEvalOptions::Check() const {
  MAGIST3R_REQUIRE(rpe_delta >= 1, "--rpe-delta must be >= 1, got ",
                   rpe_delta);
}

namespace {

std::vector<std::pair<int, int>> AssociateByTimestamp(const Trajectory& est, const Trajectory& gt,
                                                      double max_dt) {
  // Ground truth sorted by time; each estimate proposes its nearest neighbours
  // on both sides; the closest pairs are accepted first, one-to-one.
  std::vector<int> order(gt.size());
  std::iota(order.begin(), order.end(), 0);
  std::sort(order.begin(), order.end(),
            [&](int a, int b) { return gt[a].timestamp < gt[b].timestamp; });
  std::vector<double> sorted_t(order.size());
  for (std::size_t i = 0; i < order.size(); ++i) sorted_t[i] = gt[order[i]].timestamp;

  struct Candidate {
    double dt;
    int est, gt;
  };
  std::vector<Candidate> candidates;
  for (int i = 0; i < static_cast<int>(est.size()); ++i) {
    const double t = est[i].timestamp;
    auto it = std::lower_bound(sorted_t.begin(), sorted_t.end(), t - max_dt);
    for (; it != sorted_t.end() && *it <= t + max_dt; ++it) {
      const int k = static_cast<int>(it - sorted_t.begin());
      candidates.push_back({std::abs(*it - t), i, order[k]});
    }
  }
  std::stable_sort(candidates.begin(), candidates.end(),
                   [](const Candidate& a, const Candidate& b) { return a.dt < b.dt; });
  std::vector<char> used_est(est.size(), 0), used_gt(gt.size(), 0);
  std::vector<std::pair<int, int>> pairs;
  for (const Candidate& c : candidates) {
    if (used_est[c.est] || used_gt[c.gt]) continue;
    used_est[c.est] = used_gt[c.gt] = 1;
    pairs.emplace_back(c.est, c.gt);
  }
  std::sort(pairs.begin(), pairs.end());
  return pairs;
}

long long FrameIndexOf(double t, const std::string& source, const std::string& side, int i) {
  const double r = std::round(t);
  MAGIST3R_REQUIRE(std::isfinite(t) && std::abs(t - r) <= 1e-6 && r >= 0, source, ": ", side,
                   " pose ", i, " has timestamp ", t,
                   ", but frame-index association needs non-negative integer frame indices");
  return static_cast<long long>(r);
}

}  // namespace

std::vector<std::pair<int, int>> AssociatePoses(const Trajectory& est, const Trajectory& gt,
                                                const AssociationOptions& options,
                                                const std::string& est_source) {
  options.Check();
  if (options.mode == AssociationMode::kTimestamp)
    return AssociateByTimestamp(est, gt, options.max_time_difference);
  std::unordered_map<long long, int> gt_by_index;
  for (int j = 0; j < static_cast<int>(gt.size()); ++j)
    gt_by_index.emplace(FrameIndexOf(gt[j].timestamp, "ground truth", "ground-truth", j), j);
  std::vector<std::pair<int, int>> pairs;
  std::vector<char> used(gt.size(), 0);
  for (int i = 0; i < static_cast<int>(est.size()); ++i) {
    auto it = gt_by_index.find(FrameIndexOf(est[i].timestamp, est_source, "estimated", i));
    if (it == gt_by_index.end() || used[it->second]) continue;
    used[it->second] = 1;
    pairs.emplace_back(i, it->second);
  }
  return pairs;
}

AssociatedTrajectory AssociateTrajectories(const std::string& agent, const Trajectory& est,
                                           const Trajectory& gt,
                                           const AssociationOptions& options,
                                           const std::string& est_source) {
  MAGIST3R_REQUIRE(!est.empty(), est_source, ": the trajectory of agent '", agent,
                   "' is empty");
  MAGIST3R_REQUIRE(!gt.empty(), "agent '", agent, "': the ground truth has no poses");
  const auto pairs = AssociatePoses(est, gt, options, est_source);
  if (static_cast<int>(pairs.size()) < options.min_associated) {
    ThrowError(est_source, ": only ", pairs.size(), " of its ", est.size(),
               " poses match ground-truth poses of agent '", agent, "' (need at least ",
               options.min_associated, "; association by ", ToString(options.mode),
               options.mode == AssociationMode::kTimestamp
                   ? StrCat(" within ", options.max_time_difference, " s; estimate spans [",
                            est.front().timestamp, ", ", est.back().timestamp,
                            "], ground truth [", gt.front().timestamp, ", ",
                            gt.back().timestamp, "]")
                   : std::string(),
               ")");
  }
  AssociatedTrajectory out;
  out.agent = agent;
  for (const auto& [i, j] : pairs) {
    out.timestamps.push_back(est[i].timestamp);
    out.est.push_back(est[i].world_from_cam);
    out.gt.push_back(gt[j].world_from_cam);
  }
  return out;
}

Sim3d AlignTrajectories(const std::vector<AssociatedTrajectory>& trajectories, AlignmentMode mode) {
  if (mode == AlignmentMode::kNone) return Sim3d();
  std::vector<Eigen::Vector3d> src, dst;
  std::string names;
  for (const auto& t : trajectories) {
    for (int i = 0; i < t.size(); ++i) {
      src.push_back(t.est[i].translation);
      dst.push_back(t.gt[i].translation);
    }
    names += (names.empty() ? "" : ", ") + t.agent;
  }
  if (mode == AlignmentMode::kSim3) {
    const Sim3Alignment a = EstimateSim3(src, dst);
    MAGIST3R_REQUIRE(a.success, "cannot align the trajectory of ", names, " (sim3): ", a.failure);
    return a.dst_from_src;
  }
  const Rigid3Alignment a = EstimateRigid3(src, dst);
  MAGIST3R_REQUIRE(a.success, "cannot align the trajectory of ", names, " (se3): ", a.failure);
  return Sim3d(a.dst_from_src);
}

Rigid3d AlignPose(const Sim3d& gt_from_est, const Rigid3d& est_world_from_cam) {
  return gt_from_est.TransformPose(est_world_from_cam);
}

ErrorStats ComputeStats(const std::vector<double>& values) {
  ErrorStats s;
  s.count = static_cast<int>(values.size());
  if (values.empty()) return s;
  double sum = 0, sum_sq = 0;
  s.min = values[0];
  s.max = values[0];
  for (double v : values) {
    sum += v;
    sum_sq += v * v;
    s.min = std::min(s.min, v);
    s.max = std::max(s.max, v);
  }
  const double n = values.size();
  s.mean = sum / n;
  s.rmse = std::sqrt(sum_sq / n);
  double var = 0;
  for (double v : values) var += (v - s.mean) * (v - s.mean);
  s.std = std::sqrt(var / n);
  std::vector<double> sorted = values;
  std::sort(sorted.begin(), sorted.end());
  const std::size_t m = sorted.size() / 2;
  s.median = sorted.size() % 2 ? sorted[m] : 0.5 * (sorted[m - 1] + sorted[m]);
  return s;
}

std::vector<double> AbsolutePositionErrors(const AssociatedTrajectory& t,
                                           const Sim3d& gt_from_est) {
  std::vector<double> e(t.size());
  for (int i = 0; i < t.size(); ++i)
    e[i] = (t.gt[i].translation - gt_from_est * t.est[i].translation).norm();
  return e;
}

RelativePoseErrors ComputeRelativePoseErrors(const AssociatedTrajectory& t,
                                             const Sim3d& gt_from_est, int delta) {
  MAGIST3R_REQUIRE(delta >= 1, "RPE delta must be >= 1, got ", delta);
  RelativePoseErrors out;
  for (int i = 0; i + delta < t.size(); ++i) {
    const int j = i + delta;
    const Rigid3d est_ij = AlignPose(gt_from_est, t.est[i]).Inverse() * AlignPose(gt_from_est, t.est[j]);
    const Rigid3d gt_ij = t.gt[i].Inverse() * t.gt[j];
    const Rigid3d e = gt_ij.Inverse() * est_ij;
    out.translation.push_back(e.translation.norm());
    out.rotation_deg.push_back(e.rotation.angularDistance(Eigen::Quaterniond::Identity()) *
                               180.0 / M_PI);
  }
  return out;
}

TrajectoryMetrics EvaluateTrajectories(const std::vector<AssociatedTrajectory>& trajectories,
                                       const TrajectoryEvalOptions& options) {
  options.Check();
  MAGIST3R_REQUIRE(!trajectories.empty(), "no trajectories to evaluate");
  TrajectoryMetrics m;
  m.alignment = options.alignment;
  m.rpe_delta = options.rpe_delta;
  m.joint_gt_from_est = AlignTrajectories(trajectories, options.alignment);
  std::vector<double> all;
  for (const auto& t : trajectories) {
    AgentTrajectoryMetrics a;
    a.agent = t.agent;
    a.num_poses = t.size();
    a.gt_from_est = AlignTrajectories({t}, options.alignment);
    a.ate = ComputeStats(AbsolutePositionErrors(t, a.gt_from_est));
    a.errors_joint = AbsolutePositionErrors(t, m.joint_gt_from_est);
    a.ate_joint = ComputeStats(a.errors_joint);
    all.insert(all.end(), a.errors_joint.begin(), a.errors_joint.end());
    const RelativePoseErrors rpe = ComputeRelativePoseErrors(t, a.gt_from_est, options.rpe_delta);
    // An RPE from no pairs would read as a perfect 0.
    MAGIST3R_REQUIRE(!rpe.translation.empty(), "--rpe-delta ", options.rpe_delta, ": agent '", t.agent,
                     "' has ", t.size(), " associated poses, so no pose pairs are ", options.rpe_delta,
                     " apart (use --rpe-delta at most ", std::max(1, t.size() - 1), ")");
    a.rpe_translation = ComputeStats(rpe.translation);
    a.rpe_rotation_deg = ComputeStats(rpe.rotation_deg);
    m.agents.push_back(std::move(a));
  }
  m.ate_joint = ComputeStats(all);
  return m;
}

}  // namespace magist3r
