#include "magist3r/alignment/overlap_aligner.h"

#include <algorithm>
#include <cmath>

#include "magist3r/geometry/umeyama.h"
#include "magist3r/util/check.h"

namespace magist3r {
namespace {

// RMS of the residuals of the best `keep` share of the correspondences by
// residual, each counted with its weight: a few gross depth outliers (the
// robust fit already gives them little weight) do not decide whether the
// alignment as a whole fits.
double TrimmedRms(const std::vector<double>& residuals, const std::vector<double>& weights, double keep) {
  std::vector<std::size_t> order(residuals.size());
  for (std::size_t i = 0; i < order.size(); ++i) order[i] = i;
  std::sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) { return residuals[a] < residuals[b]; });
  double total = 0;
  for (double w : weights) total += w;
  const double budget = keep * total;
  double used = 0, sum_sq = 0;
  for (std::size_t i : order) {
    if (used >= budget) break;
    const double w = std::min(weights[i], budget - used);
    sum_sq += w * residuals[i] * residuals[i];
    used += w;
  }
  return used > 0 ? std::sqrt(sum_sq / used) : 0.0;
}

}  // namespace

OverlapAligner::OverlapAligner(const AlignerOptions& options) : options_(options) {
  options_.Check();
}

SubmapAlignment OverlapAligner::Align(const Submap& target, const Submap& source) {
  SubmapAlignment result;
  std::vector<Eigen::Vector3d> src, dst;
  std::vector<double> weights;
  int shared_frames = 0;
  for (const DenseFrame& b : source.dense) {
    const DenseFrame* a = target.Dense(b.frame);
    if (a == nullptr) continue;
    if (a->depth.width != b.depth.width || a->depth.height != b.depth.height) continue;
    ++shared_frames;
    const int w = b.depth.width, h = b.depth.height;
    for (int v = 0; v < h; v += options_.sample_stride) {
      for (int u = 0; u < w; u += options_.sample_stride) {
        const std::size_t i = static_cast<std::size_t>(v) * w + u;
        const float ca = a->confidence.data[i], cb = b.confidence.data[i];
        if (!(ca > 0) || !(cb > 0)) continue;
        const Eigen::Vector3f& pa = a->point_map[i];
        const Eigen::Vector3f& pb = b.point_map[i];
        if (!pa.allFinite() || !pb.allFinite()) continue;
        src.push_back(pb.cast<double>());
        dst.push_back(pa.cast<double>());
        weights.push_back(static_cast<double>(ca) * cb);
      }
    }
  }
  result.num_correspondences = static_cast<int>(src.size());
  if (shared_frames == 0) {
    result.failure = "the submaps share no frame with dense data";
    return result;
  }
  if (result.num_correspondences < options_.min_correspondences) {
    result.failure = StrCat("too few valid correspondences (", result.num_correspondences, " < ",
                            options_.min_correspondences, ")");
    return result;
  }
  const double scale_ref = target.median_depth > 0 ? target.median_depth : 1.0;
  RobustAlignmentOptions robust;
  robust.huber_threshold = options_.huber_relative * scale_ref;
  robust.max_iterations = 20;
  robust.weight_tolerance = 1e-4;
  const bool metric = target.metric_scale && source.metric_scale;
  std::vector<double> used_weights(weights.size());
  if (metric) {
    const RobustRigid3Alignment r = EstimateRigid3Robust(src, dst, robust, weights);
    if (!r.success) {
      result.failure = "rigid alignment failed: " + r.failure;
      return result;
    }
    result.target_from_source = Sim3d(r.dst_from_src);
    result.num_inliers = r.num_inliers;
    result.rms = TrimmedRms(r.residuals, weights, options_.rms_keep);
    for (std::size_t i = 0; i < weights.size(); ++i) used_weights[i] = weights[i] * r.robust_weights[i];
  } else {
    const RobustSim3Alignment r = EstimateSim3Robust(src, dst, robust, weights);
    if (!r.success) {
      result.failure = "Sim(3) alignment failed: " + r.failure;
      return result;
    }
    result.target_from_source = r.dst_from_src;
    result.num_inliers = r.num_inliers;
    result.rms = TrimmedRms(r.residuals, weights, options_.rms_keep);
    for (std::size_t i = 0; i < weights.size(); ++i) used_weights[i] = weights[i] * r.robust_weights[i];
  }
  result.relative_rms = result.rms / scale_ref;
  if (!(result.relative_rms <= options_.max_relative_rms)) {
    result.failure = StrCat("residual too large (relative RMS ", result.relative_rms, " > ",
                            options_.max_relative_rms, ")");
    return result;
  }
  if (result.num_inliers < options_.min_inlier_ratio * result.num_correspondences) {
    result.failure = StrCat("too few inliers (", result.num_inliers, " of ",
                            result.num_correspondences, " correspondences)");
    return result;
  }
  const double sigma = std::max(result.rms, 1e-6 * scale_ref);
  result.information = PointAlignmentInformation(result.target_from_source, src, used_weights, sigma,
                                                 options_.information_effective_points, metric);
  result.success = true;
  return result;
}

}  // namespace magist3r
