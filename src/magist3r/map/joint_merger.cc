// The `joint` merge (MAGiSt3R): the point-map source predicts one window over
// frames of both submaps (each side's keyframe and its nearest frames); each
// side's keyframe is aligned to that joint prediction, and the two
// alignments give query_from_candidate with its propagated covariance.
#include <algorithm>
#include <cmath>

#include <Eigen/Dense>

#include "magist3r/frontend/point_map_source.h"
#include "magist3r/geometry/lie.h"
#include "magist3r/map/loop_merger.h"
#include "magist3r/util/check.h"
#include "magist3r/util/timer.h"

namespace magist3r {
namespace {


class JointMerger final : public LoopMerger {
 public:
  JointMerger(const LoopMergerOptions& options, JointPredictor joint)
      : options_(options), joint_(std::move(joint)), overlap_(CreateSubmapAligner("overlap", options.aligner)),
        points_(CreatePointsMerger()) {}
  MergeStrategy strategy() const override { return MergeStrategy::kJoint; }
  LoopMergeResult Merge(const LoopMergeInput& input) override;
  LoopMergerStats stats() const override { return stats_; }

 private:
  // The joint estimate alone (Merge adds the fallback).
  // *rotation_deg: degrees between it and the feature matches' estimate
  // (-1 where no joint estimate was made).
  LoopMergeResult MergeJoint(const LoopMergeInput& input, double* rotation_deg);

  LoopMergerOptions options_;
  JointPredictor joint_;
  std::unique_ptr<SubmapAligner> overlap_;  // each side to the joint prediction
  std::unique_ptr<LoopMerger> points_;     // joint_fallback_points
  LoopMergerStats stats_;
};

}  // namespace

LoopMergeResult JointMerger::Merge(const LoopMergeInput& input) {
  double rotation_deg = -1;
  LoopMergeResult out = MergeJoint(input, &rotation_deg);
  if (out.success || !options_.joint_fallback_points) return out;
  if (rotation_deg > options_.joint_fallback_max_rotation_deg) {
    out.failure += StrCat("; too far from them for the points fallback (over ",
                          options_.joint_fallback_max_rotation_deg, " deg)");
    return out;
  }
  // The verified feature matches' own estimate; the loop keeps no failure
  // (it is accepted); `fallback` says why the joint estimate was not used.
  stats_.joint_fallbacks++;
  LoopMergeResult points = points_->Merge(input);
  points.fallback = out.failure;
  return points;
}

LoopMergeResult JointMerger::MergeJoint(const LoopMergeInput& input, double* rotation_deg) {
  MAGIST3R_CHECK(input.query != nullptr && input.candidate != nullptr && input.verification != nullptr);
  const Submap& query = *input.query;
  const Submap& candidate = *input.candidate;
  LoopMergeResult out;
  JointWindowRequest request;
  request.window_index = 1000000 + stats_.joint_windows;
  const std::vector<int> qf = FramesNearKeyframe(query, options_.joint_frames_per_side);
  const std::vector<int> cf = FramesNearKeyframe(candidate, options_.joint_frames_per_side);
  for (int f : qf) request.frames.push_back({query.agent, f});
  for (int f : cf) request.frames.push_back({candidate.agent, f});
  WindowPrediction p;
  Timer t;
  stats_.joint_windows++;
  try {
    p = joint_(request);
  } catch (const Error& e) {
    out.failure = StrCat("joint: the joint window could not be predicted: ", e.what());
    return out;
  }
  stats_.joint_seconds += t.Seconds();
  if (p.frames.size() != request.frames.size()) {
    out.failure = StrCat("joint: the source returned ", p.frames.size(), " frames for a joint window of ",
                         request.frames.size());
    return out;
  }
  for (FramePrediction& f : p.frames) SanitizePrediction(f);
  // Each side's keyframe in the joint frame J: query_from_J and candidate_from_J.
  const SubmapAlignment aq = overlap_->Align(query, OneFrameSubmap(p, 0, qf[0]));
  if (!aq.success) {
    out.failure = "joint: query side: " + aq.failure;
    return out;
  }
  const SubmapAlignment ac = overlap_->Align(candidate, OneFrameSubmap(p, qf.size(), cf[0]));
  if (!ac.success) {
    out.failure = "joint: candidate side: " + ac.failure;
    return out;
  }
  out.query_from_candidate = aq.target_from_source * ac.target_from_source.Inverse();
  // query_from_J Exp(d1) (candidate_from_J Exp(d2))^-1
  //   = query_from_candidate Exp(Ad(candidate_from_J) (d1 - d2)).
  const Eigen::Matrix<double, 7, 7> A = Sim3Adjoint(ac.target_from_source);
  const Eigen::Matrix<double, 7, 7> cov =
      A * (CovarianceOf(aq.information) + CovarianceOf(ac.information)) * A.transpose();
  out.information = CovarianceOf(cov);
  out.information = 0.5 * (out.information + out.information.transpose()).eval();
  out.failure = FeatureDisagreement(out.query_from_candidate, input, options_, "joint", rotation_deg);
  if (!out.failure.empty()) return out;
  out.success = true;
  return out;
}

std::unique_ptr<LoopMerger> CreateJointMerger(const LoopMergerOptions& options, JointPredictor joint) {
  return std::make_unique<JointMerger>(options, std::move(joint));
}

}  // namespace magist3r
