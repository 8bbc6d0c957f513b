#include "magist3r/map/loop_merger.h"

#include <algorithm>
#include <cmath>

#include <Eigen/Dense>

#include "magist3r/geometry/lie.h"
#include "magist3r/util/check.h"

namespace magist3r {

MergeStrategy ParseMergeStrategy(const std::string& name) {
  if (name == "points") return MergeStrategy::kPoints;
  if (name == "ricp") return MergeStrategy::kRicp;
  if (name == "joint") return MergeStrategy::kJoint;
  if (name == "magma") return MergeStrategy::kMagma;
  ThrowError("--merge: unknown inter-agent merge '", name, "' (expected points, ricp, joint or magma)");
}

std::string MergeStrategyName(MergeStrategy strategy) {
  switch (strategy) {
    case MergeStrategy::kPoints: return "points";
    case MergeStrategy::kRicp: return "ricp";
    case MergeStrategy::kJoint: return "joint";
    case MergeStrategy::kMagma: return "magma";
  }
  return "?";
}

void LoopMergerOptions::Check() const {
  aligner.Check();
  MAGIST3R_REQUIRE(joint_frames_per_side >= 1, "--joint-frames must be >= 1, got ",
                   joint_frames_per_side);
  MAGIST3R_REQUIRE(joint_max_rotation_deg > 0, "option joint_max_rotation_deg must be > 0, got ",
                   joint_max_rotation_deg);
  MAGIST3R_REQUIRE(joint_fallback_max_rotation_deg >= 0 && joint_fallback_max_rotation_deg <= 180,
                   "--joint-fallback-max-rotation must be in [0, 180] degrees, got ", joint_fallback_max_rotation_deg);
  MAGIST3R_REQUIRE(joint_max_scale_ratio > 0, "option joint_max_scale_ratio must be > 0, got ",
                   joint_max_scale_ratio);
  MAGIST3R_REQUIRE(joint_max_translation_relative > 0,
                   "option joint_max_translation_relative must be > 0, got ",
                   joint_max_translation_relative);
  MAGIST3R_REQUIRE(magma_refs >= 1 && magma_refs <= 64, "--magma-refs must be in [1, 64], got ", magma_refs);
  MAGIST3R_REQUIRE(magma_views >= 1 && magma_views <= 64, "--magma-views must be in [1, 64], got ", magma_views);
  MAGIST3R_REQUIRE(magma_min_inlier_ratio >= 0 && magma_min_inlier_ratio <= 1,
                   "option magma_min_inlier_ratio must be in [0, 1], got ", magma_min_inlier_ratio);
}

std::vector<int> FramesNearKeyframe(const Submap& submap, int count) {
  std::vector<int> out{submap.Keyframe().frame};
  const int n = static_cast<int>(submap.frames.size());
  for (int step = 1; static_cast<int>(out.size()) < count && step < n; ++step) {
    for (int i : {submap.keyframe + step, submap.keyframe - step}) {
      if (i >= 0 && i < n && static_cast<int>(out.size()) < count) out.push_back(submap.frames[i].frame);
    }
  }
  return out;
}

Submap OneFrameSubmap(const WindowPrediction& p, std::size_t i, int frame) {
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

Eigen::Matrix<double, 7, 7> CovarianceOf(const Eigen::Matrix<double, 7, 7>& information) {
  return information.completeOrthogonalDecomposition().pseudoInverse();
}

std::string FeatureDisagreement(const Sim3d& j, const LoopMergeInput& input, const LoopMergerOptions& options,
                                const std::string& strategy, double* rotation_deg) {
  const Sim3d& feature_estimate = input.verification->query_submap_from_candidate_submap;
  const double rot_deg = RotationAngle(j.rotation, feature_estimate.rotation) * 180 / M_PI;
  if (rotation_deg != nullptr) *rotation_deg = rot_deg;
  if (!options.joint_check_features) return "";
  const Submap& query = *input.query;
  const double dscale = std::abs(std::log(j.scale / feature_estimate.scale));
  // Where each puts the candidate's keyframe camera, relative to the query's depth.
  const Eigen::Vector3d c = input.candidate->Keyframe().submap_from_cam.translation;
  const double dt =
      (j * c - feature_estimate * c).norm() / std::max(1e-9, query.median_depth > 0 ? query.median_depth : 1.0);
  if (rot_deg > options.joint_max_rotation_deg || dscale > options.joint_max_scale_ratio ||
      dt > options.joint_max_translation_relative) {
    return StrCat(strategy, ": the ", strategy, " estimate disagrees with the verified feature matches (",
                  static_cast<int>(std::lround(rot_deg)), " deg, scale ", std::exp(dscale), "x, ", dt,
                  " of the depth apart)");
  }
  return "";
}

std::unique_ptr<LoopMerger> CreateLoopMerger(MergeStrategy strategy, const LoopMergerOptions& options,
                                             JointPredictor joint, MagmaPredictor magma) {
  options.Check();
  switch (strategy) {
    case MergeStrategy::kPoints: return CreatePointsMerger();
    case MergeStrategy::kRicp: return CreateRicpMerger(options);
    case MergeStrategy::kJoint:
      MAGIST3R_REQUIRE(joint != nullptr,
                       "--merge joint needs a point-map source that predicts windows of several "
                       "agents' frames (simulated or vggt)");
      return CreateJointMerger(options, std::move(joint));
    case MergeStrategy::kMagma:
      MAGIST3R_REQUIRE(magma != nullptr,
                       "--merge magma needs MAGMA and its token backbones (--magma-weights or "
                       "--magma-random-weights, --vggt-omega-weights and --salad-weights)");
      return CreateMagmaMerger(options, std::move(magma));
  }
  MAGIST3R_CHECK(false, "unknown merge strategy ", static_cast<int>(strategy));
  return nullptr;
}

}  // namespace magist3r
