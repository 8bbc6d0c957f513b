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

// The keyframe and the frames of `submap` nearest to it, up to `count`.
std::vector<int> JointFramesOf(const Submap& submap, int count) {
  std::vector<int> out{submap.Keyframe().frame};
  const int n = static_cast<int>(submap.frames.size());
  for (int step = 1; static_cast<int>(out.size()) < count && step < n; ++step) {
    for (int i : {submap.keyframe + step, submap.keyframe - step}) {
      if (i >= 0 && i < n && static_cast<int>(out.size()) < count) out.push_back(submap.frames[i].frame);
    }
  }
  return out;
}

// The joint prediction's frame `i` as a one-frame submap (frame id `frame`).
Submap JointView(const WindowPrediction& p, std::size_t i, int frame) {
  Submap s;
  s.metric_scale = p.metric_scale;
  const FramePrediction& f = p.frames[i];
  DenseFrame d;
  d.frame = frame;
  d.camera = f.camera;
  d.submap_from_cam = f.window_from_cam;
  d.depth = f.depth;
  d.confidence = f.confidence;
  d.point_map = f.point_map;
  s.dense.push_back(std::move(d));
  SubmapFrame sf;
  sf.frame = frame;
  sf.camera = f.camera;
  sf.submap_from_cam = f.window_from_cam;
  s.frames.push_back(sf);
  return s;
}

Eigen::Matrix<double, 7, 7> Covariance(const Eigen::Matrix<double, 7, 7>& information) {
  return information.completeOrthogonalDecomposition().pseudoInverse();
}


class JointMerger final : public LoopMerger {
 public:
  JointMerger(const LoopMergerOptions& options, JointPredictor joint)
      : options_(options), joint_(std::move(joint)), overlap_(CreateSubmapAligner("overlap", options.aligner)) {}
  MergeStrategy strategy() const override { return MergeStrategy::kJoint; }
  LoopMergeResult Merge(const LoopMergeInput& input) override;
  LoopMergerStats stats() const override { return stats_; }

 private:
  LoopMergerOptions options_;
  JointPredictor joint_;
  std::unique_ptr<SubmapAligner> overlap_;  // each side to the joint prediction
  LoopMergerStats stats_;
};

}  // namespace

LoopMergeResult JointMerger::Merge(const LoopMergeInput& input) {
  MAGIST3R_CHECK(input.query != nullptr && input.candidate != nullptr && input.verification != nullptr);
  const Submap& query = *input.query;
  const Submap& candidate = *input.candidate;
  const Sim3d& feature_estimate = input.verification->query_submap_from_candidate_submap;
  LoopMergeResult out;
  JointWindowRequest request;
  request.window_index = 1000000 + stats_.joint_windows;
  const std::vector<int> qf = JointFramesOf(query, options_.joint_frames_per_side);
  const std::vector<int> cf = JointFramesOf(candidate, options_.joint_frames_per_side);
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
  const SubmapAlignment aq = overlap_->Align(query, JointView(p, 0, qf[0]));
  if (!aq.success) {
    out.failure = "joint: query side: " + aq.failure;
    return out;
  }
  const SubmapAlignment ac = overlap_->Align(candidate, JointView(p, qf.size(), cf[0]));
  if (!ac.success) {
    out.failure = "joint: candidate side: " + ac.failure;
    return out;
  }
  out.query_from_candidate = aq.target_from_source * ac.target_from_source.Inverse();
  // query_from_J Exp(d1) (candidate_from_J Exp(d2))^-1
  //   = query_from_candidate Exp(Ad(candidate_from_J) (d1 - d2)).
  const Eigen::Matrix<double, 7, 7> A = Sim3Adjoint(ac.target_from_source);
  const Eigen::Matrix<double, 7, 7> cov =
      A * (Covariance(aq.information) + Covariance(ac.information)) * A.transpose();
  out.information = Covariance(cov);
  out.information = 0.5 * (out.information + out.information.transpose()).eval();
  if (options_.joint_check_features) {
    const Sim3d& j = out.query_from_candidate;
    const double rot_deg = RotationAngle(j.rotation, feature_estimate.rotation) * 180 / M_PI;
    const double dscale = std::abs(std::log(j.scale / feature_estimate.scale));
    // Where each puts the candidate's keyframe camera, relative to the query's depth.
    const Eigen::Vector3d c = candidate.Keyframe().submap_from_cam.translation;
    const double dt = (j * c - feature_estimate * c).norm() /
                      std::max(1e-9, query.median_depth > 0 ? query.median_depth : 1.0);
    if (rot_deg > options_.joint_max_rotation_deg || dscale > options_.joint_max_scale_ratio ||
        dt > options_.joint_max_translation_relative) {
      out.failure = StrCat("joint: the joint estimate disagrees with the verified feature matches (",
                           static_cast<int>(std::lround(rot_deg)), " deg, scale ",
                           std::exp(dscale), "x, ", dt, " of the depth apart)");
      return out;
    }
  }
  out.success = true;
  return out;
}

std::unique_ptr<LoopMerger> CreateJointMerger(const LoopMergerOptions& options, JointPredictor joint) {
  return std::make_unique<JointMerger>(options, std::move(joint));
}

}  // namespace magist3r
