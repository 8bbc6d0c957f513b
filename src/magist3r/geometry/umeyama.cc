#include "magist3r/geometry/umeyama.h"

#include <algorithm>
#include <cmath>

#include <Eigen/SVD>

#include "magist3r/util/check.h"

namespace magist3r {
namespace {

// Relative size of the second singular value of the cross-covariance below
// which the rotation is not determined (collinear or coincident points).
constexpr double kRankTolerance = 1e-10;

Sim3Alignment Umeyama(const std::vector<Eigen::Vector3d>& src,
                      const std::vector<Eigen::Vector3d>& dst, const std::vector<double>& weights,
                      bool with_scale) {
  MAGIST3R_CHECK(src.size() == dst.size(), "src has ", src.size(), " points, dst ", dst.size());
  MAGIST3R_CHECK(weights.empty() || weights.size() == src.size(), "weights has ", weights.size(),
                 " entries for ", src.size(), " points");
  Sim3Alignment out;
  const std::size_t n = src.size();
  auto w = [&](std::size_t i) { return weights.empty() ? 1.0 : weights[i]; };

  double total = 0;
  int count = 0;
  Eigen::Vector3d mean_src = Eigen::Vector3d::Zero(), mean_dst = Eigen::Vector3d::Zero();
  for (std::size_t i = 0; i < n; ++i) {
    const double wi = w(i);
    if (!(wi >= 0) || !std::isfinite(wi)) {
      out.failure = StrCat("weight ", i, " is ", wi, " (must be finite and >= 0)");
      return out;
    }
    if (wi == 0) continue;
    if (!src[i].allFinite() || !dst[i].allFinite()) {
      out.failure = StrCat("correspondence ", i, " has a non-finite coordinate");
      return out;
    }
    total += wi;
    ++count;
    mean_src += wi * src[i];
    mean_dst += wi * dst[i];
  }
  out.num_points = count;
  if (count < 3) {
    out.failure = StrCat("need at least 3 correspondences with positive weight, got ", count);
    return out;
  }
  mean_src /= total;
  mean_dst /= total;

  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();  // sum w (dst - md)(src - ms)^T / W
  double var_src = 0, var_dst = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const double wi = w(i);
    if (wi == 0) continue;
    const Eigen::Vector3d a = src[i] - mean_src, b = dst[i] - mean_dst;
    cov += wi * b * a.transpose();
    var_src += wi * a.squaredNorm();
    var_dst += wi * b.squaredNorm();
  }
  cov /= total;
  var_src /= total;
  var_dst /= total;
  if (!(var_src > 0)) {
    out.failure = "the source points coincide";
    return out;
  }
  if (!(var_dst > 0)) {
    out.failure = "the destination points coincide";
    return out;
  }

  const Eigen::JacobiSVD<Eigen::Matrix3d> svd(cov, Eigen::ComputeFullU | Eigen::ComputeFullV);
  const Eigen::Vector3d d = svd.singularValues();
  if (!(d(1) > kRankTolerance * std::sqrt(var_src * var_dst))) {
    out.failure = "the points are collinear (rotation not determined)";
    return out;
  }
  const Eigen::Matrix3d& U = svd.matrixU();
  const Eigen::Matrix3d& V = svd.matrixV();
  Eigen::Vector3d S(1, 1, 1);
  if (U.determinant() * V.determinant() < 0) S(2) = -1;
  const Eigen::Matrix3d R = U * S.asDiagonal() * V.transpose();
  const double scale = with_scale ? d.dot(S) / var_src : 1.0;
  if (!(scale > 0) || !std::isfinite(scale)) {
    out.failure = StrCat("the estimated scale is ", scale);
    return out;
  }
  const Eigen::Vector3d t = mean_dst - scale * (R * mean_src);
  out.dst_from_src = Sim3d(scale, R, t);

  double sum_sq = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const double wi = w(i);
    if (wi == 0) continue;
    sum_sq += wi * (dst[i] - out.dst_from_src * src[i]).squaredNorm();
  }
  out.rms_residual = std::sqrt(sum_sq / total);
  out.success = true;
  return out;
}

Rigid3Alignment ToRigid(const Sim3Alignment& a) {
  Rigid3Alignment r;
  r.success = a.success;
  r.failure = a.failure;
  r.dst_from_src = a.dst_from_src.ToRigid();
  r.rms_residual = a.rms_residual;
  r.num_points = a.num_points;
  return r;
}

template <typename Transform>
std::vector<double> Residuals(const Transform& T, const std::vector<Eigen::Vector3d>& src,
                              const std::vector<Eigen::Vector3d>& dst) {
  MAGIST3R_CHECK(src.size() == dst.size());
  std::vector<double> r(src.size());
  for (std::size_t i = 0; i < src.size(); ++i) r[i] = (dst[i] - T * src[i]).norm();
  return r;
}

RobustSim3Alignment Robust(const std::vector<Eigen::Vector3d>& src,
                           const std::vector<Eigen::Vector3d>& dst,
                           const RobustAlignmentOptions& options,
                           const std::vector<double>& weights, bool with_scale) {
  options.Check();
  RobustSim3Alignment out;
  Sim3Alignment fit = Umeyama(src, dst, weights, with_scale);
  const std::size_t n = src.size();
  auto prior = [&](std::size_t i) { return weights.empty() ? 1.0 : weights[i]; };
  std::vector<double> robust(n, 1.0), combined(n);
  for (std::size_t i = 0; i < n; ++i)
    if (prior(i) == 0) robust[i] = 0;
  const double k = options.huber_threshold;
  int it = 0;
  while (fit.success && it < options.max_iterations) {
    const std::vector<double> r = Residuals(fit.dst_from_src, src, dst);
    double max_change = 0;
    for (std::size_t i = 0; i < n; ++i) {
      const double wi = prior(i) == 0 ? 0.0 : (r[i] <= k ? 1.0 : k / r[i]);
      max_change = std::max(max_change, std::abs(wi - robust[i]));
      robust[i] = wi;
      combined[i] = prior(i) * wi;
    }
    if (max_change <= options.weight_tolerance) break;
    ++it;
    Sim3Alignment next = Umeyama(src, dst, combined, with_scale);
    if (!next.success) break;  // keep the last good estimate
    fit = std::move(next);
  }
  static_cast<Sim3Alignment&>(out) = fit;
  out.iterations = it;
  if (!fit.success) return out;
  out.residuals = Residuals(fit.dst_from_src, src, dst);
  out.robust_weights.assign(n, 0.0);
  double sum_sq = 0, total = 0;
  for (std::size_t i = 0; i < n; ++i) {
    if (prior(i) == 0) continue;
    const double r = out.residuals[i];
    out.robust_weights[i] = r <= k ? 1.0 : k / r;
    if (r <= k) ++out.num_inliers;
    sum_sq += prior(i) * r * r;
    total += prior(i);
  }
  out.rms_residual = std::sqrt(sum_sq / total);
  return out;
}

RobustRigid3Alignment ToRigid(const RobustSim3Alignment& a) {
  RobustRigid3Alignment r;
  static_cast<Rigid3Alignment&>(r) = ToRigid(static_cast<const Sim3Alignment&>(a));
  r.robust_weights = a.robust_weights;
  r.residuals = a.residuals;
  r.num_inliers = a.num_inliers;
  r.iterations = a.iterations;
  return r;
}

}  // namespace

Sim3Alignment EstimateSim3(const std::vector<Eigen::Vector3d>& src,
                           const std::vector<Eigen::Vector3d>& dst,
                           const std::vector<double>& weights) {
  return Umeyama(src, dst, weights, /*with_scale=*/true);
}

Rigid3Alignment EstimateRigid3(const std::vector<Eigen::Vector3d>& src,
                               const std::vector<Eigen::Vector3d>& dst,
                               const std::vector<double>& weights) {
  return ToRigid(Umeyama(src, dst, weights, /*with_scale=*/false));
}

std::vector<double> AlignmentResiduals(const Sim3d& dst_from_src,
                                       const std::vector<Eigen::Vector3d>& src,
                                       const std::vector<Eigen::Vector3d>& dst) {
  return Residuals(dst_from_src, src, dst);
}

std::vector<double> AlignmentResiduals(const Rigid3d& dst_from_src,
                                       const std::vector<Eigen::Vector3d>& src,
                                       const std::vector<Eigen::Vector3d>& dst) {
  return Residuals(dst_from_src, src, dst);
}

void RobustAlignmentOptions::Check() const {
  MAGIST3R_REQUIRE(std::isfinite(huber_threshold) && huber_threshold > 0,
                   "RobustAlignmentOptions.huber_threshold must be positive, got ",
                   huber_threshold);
  MAGIST3R_REQUIRE(max_iterations >= 0,
                   "RobustAlignmentOptions.max_iterations must be >= 0, got ", max_iterations);
  MAGIST3R_REQUIRE(std::isfinite(weight_tolerance) && weight_tolerance >= 0,
                   "RobustAlignmentOptions.weight_tolerance must be >= 0, got ", weight_tolerance);
}

RobustSim3Alignment EstimateSim3Robust(const std::vector<Eigen::Vector3d>& src,
                                       const std::vector<Eigen::Vector3d>& dst,
                                       const RobustAlignmentOptions& options,
                                       const std::vector<double>& weights) {
  return Robust(src, dst, options, weights, /*with_scale=*/true);
}

RobustRigid3Alignment EstimateRigid3Robust(const std::vector<Eigen::Vector3d>& src,
                                           const std::vector<Eigen::Vector3d>& dst,
                                           const RobustAlignmentOptions& options,
                                           const std::vector<double>& weights) {
  return ToRigid(Robust(src, dst, options, weights, /*with_scale=*/false));
}

}  // namespace magist3r
