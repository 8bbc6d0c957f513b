// The `magma` merge (MAGiSt3R, section 3.3): MAGMA registers frames of the
// candidate's submap (the new views) against frames of the query's (the
// references). The predictor (the networks, outside this torch-free layer)
// predicts each group with the point-map source and runs MAGMA; here the new
// views' points are registered to MAGMA's by RANSAC Sim(3) with the official
// pipeline's gates (official/registration.h), and each side is aligned to
// its group through its keyframe:
//   query_from_candidate = query_from_R * R_from_N * (candidate_from_N)^-1
// with the three covariances propagated. As with joint, an estimate that
// disagrees with the verified feature matches is refused.
#include <algorithm>
#include <cmath>

#include <Eigen/Dense>

#include "magist3r/geometry/lie.h"
#include "magist3r/map/loop_merger.h"
#include "magist3r/official/registration.h"
#include "magist3r/util/check.h"
#include "magist3r/util/timer.h"

namespace magist3r {
namespace {

using Mat7 = Eigen::Matrix<double, 7, 7>;

class MagmaLoopMerger final : public LoopMerger {
 public:
  MagmaLoopMerger(const LoopMergerOptions& options, MagmaPredictor magma)
      : options_(options), magma_(std::move(magma)), overlap_(CreateSubmapAligner("overlap", options.aligner)) {}
  MergeStrategy strategy() const override { return MergeStrategy::kMagma; }
  LoopMergeResult Merge(const LoopMergeInput& input) override;
  LoopMergerStats stats() const override { return stats_; }

 private:
  LoopMergerOptions options_;
  MagmaPredictor magma_;
  std::unique_ptr<SubmapAligner> overlap_;
  LoopMergerStats stats_;
};

LoopMergeResult MagmaLoopMerger::Merge(const LoopMergeInput& input) {
  MAGIST3R_CHECK(input.query != nullptr && input.candidate != nullptr && input.verification != nullptr);
  const Submap& query = *input.query;
  const Submap& candidate = *input.candidate;
  LoopMergeResult out;
  MagmaMergeRequest request;
  const int index = stats_.magma_merges++;
  request.references.window_index = 2000000 + 2 * index;
  request.new_views.window_index = 2000000 + 2 * index + 1;
  const std::vector<int> qf = FramesNearKeyframe(query, options_.magma_refs);
  const std::vector<int> cf = FramesNearKeyframe(candidate, options_.magma_views);
  for (int f : qf) request.references.frames.push_back({query.agent, f});
  for (int f : cf) request.new_views.frames.push_back({candidate.agent, f});
  MagmaMergePrediction p;
  Timer timer;
  try {
    p = magma_(request);
  } catch (const Error& e) {
    out.failure = StrCat("magma: the merge could not be predicted: ", e.what());
    return out;
  }
  stats_.magma_seconds += timer.Seconds();
  if (p.references.frames.size() != qf.size() || p.new_views.frames.size() != cf.size() ||
      p.source.size() != p.target.size() || p.source.size() != p.confidence.size()) {
    out.failure = StrCat("magma: the predictor returned ", p.references.frames.size(), " + ",
                         p.new_views.frames.size(), " frames for ", qf.size(), " + ", cf.size(), " and ",
                         p.source.size(), " / ", p.target.size(), " / ", p.confidence.size(), " correspondences");
    return out;
  }
  for (FramePrediction& f : p.references.frames) SanitizePrediction(f);
  for (FramePrediction& f : p.new_views.frames) SanitizePrediction(f);

  // MAGMA's registration: R_from_N.
  official::RansacSim3Options ro;
  ro.seed = 42 + static_cast<std::uint64_t>(index);
  if (p.source.size() < static_cast<std::size_t>(ro.sample_size)) {
    out.failure = StrCat("magma: ", p.source.size(), " confident points in the new views, too few to register");
    return out;
  }
  const official::Sim3Estimate reg = official::RansacSim3(p.source, p.target, p.confidence, ro);
  double inlier_conf = 0;
  std::vector<Eigen::Vector3d> inlier_src;
  std::vector<double> inlier_w, inlier_res;
  for (std::size_t k = 0; k < reg.inliers.size(); ++k) {
    if (!reg.inliers[k]) continue;
    inlier_conf += p.confidence[k];
    inlier_src.push_back(p.source[k]);
    inlier_w.push_back(1.0);
    inlier_res.push_back((reg.dst_from_src * p.source[k] - p.target[k]).norm());
  }
  if (!inlier_src.empty()) inlier_conf /= static_cast<double>(inlier_src.size());
  official::PlacementOptions gates;
  gates.min_inlier_ratio = options_.magma_min_inlier_ratio;
  gates.min_inlier_conf = options_.magma_min_inlier_conf;
  const official::GateResult g = official::CheckGates(reg, inlier_conf, gates);
  if (!g.passed) {
    out.failure = "magma: MAGMA's registration failed its gates: " + g.failure;
    return out;
  }
  // Each side to its group through its keyframe.
  const SubmapAlignment aq = overlap_->Align(query, OneFrameSubmap(p.references, 0, qf[0]));
  if (!aq.success) {
    out.failure = "magma: query side: " + aq.failure;
    return out;
  }
  const SubmapAlignment ac = overlap_->Align(candidate, OneFrameSubmap(p.new_views, 0, cf[0]));
  if (!ac.success) {
    out.failure = "magma: candidate side: " + ac.failure;
    return out;
  }
  const Sim3d& Q = aq.target_from_source;  // query_from_R
  const Sim3d& M = reg.dst_from_src;       // R_from_N
  const Sim3d& C = ac.target_from_source;  // candidate_from_N
  out.query_from_candidate = Q * M * C.Inverse();
  // Right perturbations: Q Exp(q) M Exp(m) (C Exp(c))^-1 = X Exp(Ad(C M^-1) q + Ad(C) (m - c)).
  std::nth_element(inlier_res.begin(), inlier_res.begin() + inlier_res.size() / 2, inlier_res.end());
  const double sigma = std::max(1e-9, 1.4826 * inlier_res[inlier_res.size() / 2]);
  const Mat7 reg_info = PointAlignmentInformation(M, inlier_src, inlier_w, sigma,
                                                  options_.aligner.information_effective_points, false);
  const Mat7 Acm = Sim3Adjoint(C * M.Inverse()), Ac = Sim3Adjoint(C);
  const Mat7 cov = Acm * CovarianceOf(aq.information) * Acm.transpose() +
                   Ac * (CovarianceOf(reg_info) + CovarianceOf(ac.information)) * Ac.transpose();
  out.information = CovarianceOf(cov);
  out.information = 0.5 * (out.information + out.information.transpose()).eval();
  out.failure = FeatureDisagreement(out.query_from_candidate, input, options_, "magma");
  if (!out.failure.empty()) return out;
  out.success = true;
  return out;
}

}  // namespace

std::unique_ptr<LoopMerger> CreateMagmaMerger(const LoopMergerOptions& options, MagmaPredictor magma) {
  return std::make_unique<MagmaLoopMerger>(options, std::move(magma));
}

}  // namespace magist3r
