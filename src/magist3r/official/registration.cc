#include "magist3r/official/registration.h"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <random>

#include <Eigen/SVD>

#include "magist3r/util/check.h"

namespace magist3r::official {
namespace {

// torch.median: the lower of the two middle values for an even count.
double LowerMedian(std::vector<double> v) {
  if (v.empty()) return 0;
  auto mid = v.begin() + (v.size() - 1) / 2;
  std::nth_element(v.begin(), mid, v.end());
  return *mid;
}

// R and s of Umeyama from the cross-covariance cov = sum w (dst - mu_d)(src - mu_s)^T.
void RotationAndScale(const Eigen::Matrix3d& cov, double src_variance, double min_variance, Eigen::Matrix3d* r,
                      double* s) {
  const Eigen::JacobiSVD<Eigen::Matrix3d> svd(cov, Eigen::ComputeFullU | Eigen::ComputeFullV);
  const Eigen::Matrix3d u = svd.matrixU(), v = svd.matrixV();
  const double det = u.determinant() * v.determinant();
  Eigen::Vector3d signs(1, 1, det > 0 ? 1.0 : det < 0 ? -1.0 : 0.0);
  *r = u * signs.asDiagonal() * v.transpose();
  *s = svd.singularValues().dot(signs) / std::max(src_variance, min_variance);
}

std::vector<double> Residuals(const Sim3d& t, const std::vector<Eigen::Vector3d>& src,
                              const std::vector<Eigen::Vector3d>& dst) {
  std::vector<double> r(src.size());
  const Eigen::Matrix3d sr = t.scale * t.RotationMatrix();
  for (std::size_t i = 0; i < src.size(); ++i) r[i] = (sr * src[i] + t.translation - dst[i]).norm();
  return r;
}

bool FiniteScale(const Sim3d& t) { return std::isfinite(t.scale) && t.scale > 0; }

template <typename T>
std::vector<T> Select(const std::vector<T>& v, const std::vector<bool>& mask) {
  std::vector<T> out;
  for (std::size_t i = 0; i < v.size(); ++i)
    if (mask[i]) out.push_back(v[i]);
  return out;
}

}  // namespace

Sim3d WeightedUmeyama(const std::vector<Eigen::Vector3d>& src, const std::vector<Eigen::Vector3d>& dst,
                      const std::vector<double>& weights) {
  MAGIST3R_CHECK(src.size() == dst.size() && src.size() == weights.size(), "WeightedUmeyama: ", src.size(), " ",
                 dst.size(), " ", weights.size());
  constexpr double kEps = 1e-9;
  std::vector<double> w(weights.size());
  double total = 0;
  for (std::size_t i = 0; i < w.size(); ++i) total += (w[i] = std::max(weights[i], 0.0));
  total = std::max(total, kEps);
  Eigen::Vector3d mu_s = Eigen::Vector3d::Zero(), mu_d = Eigen::Vector3d::Zero();
  for (std::size_t i = 0; i < w.size(); ++i) {
    w[i] /= total;
    mu_s += w[i] * src[i];
    mu_d += w[i] * dst[i];
  }
  Eigen::Matrix3d cov = kEps * Eigen::Matrix3d::Identity();
  double var = 0;
  for (std::size_t i = 0; i < w.size(); ++i) {
    const Eigen::Vector3d xs = src[i] - mu_s, xd = dst[i] - mu_d;
    cov += w[i] * xd * xs.transpose();
    var += w[i] * xs.squaredNorm();
  }
  Eigen::Matrix3d r;
  double s;
  RotationAndScale(cov, var, kEps, &r, &s);
  Sim3d out;
  out.scale = s;
  out.rotation = Eigen::Quaterniond(r).normalized();
  out.translation = mu_d - s * r * mu_s;
  return out;
}

Sim3Estimate RansacSim3(const std::vector<Eigen::Vector3d>& src, const std::vector<Eigen::Vector3d>& dst,
                        const std::vector<double>& confidence, const RansacSim3Options& o) {
  MAGIST3R_CHECK(src.size() == dst.size() && src.size() == confidence.size(), "RansacSim3 sizes");
  Sim3Estimate result;
  const std::size_t n = src.size();
  if (n < static_cast<std::size_t>(o.sample_size)) return result;
  std::mt19937_64 rng(o.seed);
  // The scored subset.
  std::vector<std::size_t> scored(n);
  std::iota(scored.begin(), scored.end(), 0);
  if (n > static_cast<std::size_t>(o.score_points)) {
    std::shuffle(scored.begin(), scored.end(), rng);
    scored.resize(o.score_points);
  }
  std::vector<double> cc(scored.size());
  for (std::size_t k = 0; k < scored.size(); ++k) cc[k] = std::max(confidence[scored[k]], 0.0);
  if (std::accumulate(cc.begin(), cc.end(), 0.0) <= 0) return result;
  // Threshold: a fraction of the median distance of the scored targets to their mean.
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (std::size_t k : scored) mean += dst[k];
  mean /= static_cast<double>(scored.size());
  std::vector<double> spread(scored.size());
  for (std::size_t k = 0; k < scored.size(); ++k) spread[k] = (dst[scored[k]] - mean).norm();
  const double thr = o.inlier_fraction * LowerMedian(spread);
  result.threshold = thr;

  std::discrete_distribution<std::size_t> draw(cc.begin(), cc.end());
  double best_score = -std::numeric_limits<double>::infinity();
  Sim3d best;
  for (int h = 0; h < o.hypotheses; ++h) {
    std::vector<std::size_t> idx(o.sample_size);
    for (auto& i : idx) i = scored[draw(rng)];
    Eigen::Vector3d ma = Eigen::Vector3d::Zero(), mb = Eigen::Vector3d::Zero();
    for (std::size_t i : idx) {
      ma += src[i];
      mb += dst[i];
    }
    ma /= o.sample_size;
    mb /= o.sample_size;
    Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
    double var = 0;
    for (std::size_t i : idx) {
      cov += (dst[i] - mb) * (src[i] - ma).transpose();
      var += (src[i] - ma).squaredNorm();
    }
    Eigen::Matrix3d r;
    double s;
    RotationAndScale(cov / o.sample_size, var / o.sample_size, 1e-12, &r, &s);
    double score = -1;
    Sim3d t;
    if (std::isfinite(s) && s > 0 && r.allFinite()) {
      t.scale = s;
      t.rotation = Eigen::Quaterniond(r).normalized();
      t.translation = mb - s * r * ma;
      const Eigen::Matrix3d sr = s * r;
      score = 0;
      for (std::size_t k = 0; k < scored.size(); ++k) {
        const std::size_t i = scored[k];
        if ((sr * src[i] + t.translation - dst[i]).norm() < thr) score += cc[k];
      }
    }
    if (score > best_score) {
      best_score = score;
      best = t;
    }
  }
  std::vector<double> r = Residuals(best, src, dst);
  std::vector<bool> mask(n);
  std::size_t count = 0;
  for (std::size_t i = 0; i < n; ++i) count += (mask[i] = r[i] < thr);
  if (count < static_cast<std::size_t>(3 * o.sample_size)) mask.assign(n, true);
  result.dst_from_src = WeightedUmeyama(Select(src, mask), Select(dst, mask), Select(confidence, mask));
  result.residuals = Residuals(result.dst_from_src, src, dst);
  result.inliers.resize(n);
  std::size_t inl = 0;
  for (std::size_t i = 0; i < n; ++i) inl += (result.inliers[i] = result.residuals[i] < thr);
  result.inlier_ratio = static_cast<double>(inl) / static_cast<double>(n);
  result.valid = FiniteScale(result.dst_from_src);
  return result;
}

Sim3Estimate IrlsSim3(const std::vector<Eigen::Vector3d>& src, const std::vector<Eigen::Vector3d>& dst) {
  std::vector<double> w(src.size(), 1.0);
  for (int round = 0; round < 3; ++round) {
    const std::vector<double> r = Residuals(WeightedUmeyama(src, dst, w), src, dst);
    const double scale = std::max(2.0 * LowerMedian(r), 1e-6);
    for (std::size_t i = 0; i < r.size(); ++i) w[i] = 1.0 / (1.0 + (r[i] / scale) * (r[i] / scale));
  }
  Sim3Estimate e;
  e.dst_from_src = WeightedUmeyama(src, dst, w);
  e.residuals = Residuals(e.dst_from_src, src, dst);
  e.valid = FiniteScale(e.dst_from_src);
  return e;
}

GateResult CheckGates(const Sim3Estimate& e, double inlier_conf, const PlacementOptions& o) {
  GateResult g;
  g.inlier_ratio = e.inlier_ratio;
  g.inlier_conf = inlier_conf;
  if (!FiniteScale(e.dst_from_src)) {
    g.failure = StrCat("scale ", e.dst_from_src.scale, " is not finite and positive");
  } else if (!(e.inlier_ratio >= o.min_inlier_ratio)) {
    g.failure = StrCat("inlier ratio ", e.inlier_ratio, " < ", o.min_inlier_ratio);
  } else if (!(inlier_conf >= o.min_inlier_conf)) {
    g.failure = StrCat("mean inlier confidence ", inlier_conf, " < ", o.min_inlier_conf);
  } else {
    g.passed = true;
  }
  return g;
}

std::optional<AnchorEstimate> EstimateAnchor(const std::vector<Eigen::Vector3d>& local_points,
                                             const std::vector<double>& local_conf,
                                             const std::vector<Eigen::Vector3d>& global_points,
                                             const PlacementOptions& o) {
  MAGIST3R_CHECK(local_points.size() == local_conf.size() && local_points.size() == global_points.size(),
                 "EstimateAnchor sizes");
  std::vector<bool> mask = TopRatioMask(local_conf, 0.5);
  int count = 0;
  for (std::size_t i = 0; i < mask.size(); ++i) {
    mask[i] = mask[i] && local_points[i].allFinite() && global_points[i].allFinite();
    count += mask[i];
  }
  if (count <= o.anchor_min_points) return std::nullopt;
  const std::vector<Eigen::Vector3d> src = Select(local_points, mask), dst = Select(global_points, mask);
  const Sim3Estimate e = IrlsSim3(src, dst);
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const auto& p : dst) mean += p;
  mean /= static_cast<double>(dst.size());
  std::vector<double> size(dst.size());
  for (std::size_t i = 0; i < dst.size(); ++i) size[i] = (dst[i] - mean).norm();
  AnchorEstimate a;
  a.global_from_local = e.dst_from_src;
  a.rel_residual = LowerMedian(e.residuals) / std::max(LowerMedian(size), 1e-9);
  return a;
}

bool AnchorAgrees(const Sim3d& ransac, const Sim3d& anchor, const PlacementOptions& o, double* rotation_deg,
                  double* scale_ratio) {
  const double trace = (ransac.RotationMatrix().transpose() * anchor.RotationMatrix()).trace();
  const double rot = std::acos((std::clamp(trace, -1.0, 3.0) - 1) / 2) * 180.0 / M_PI;
  const double ratio = ransac.scale / anchor.scale;
  if (rotation_deg) *rotation_deg = rot;
  if (scale_ratio) *scale_ratio = ratio;
  return rot <= o.anchor_rot_tol_deg && std::abs(ratio - 1) <= o.anchor_scale_tol;
}

const char* PlacementName(Placement p) {
  switch (p) {
    case Placement::kMagma:
      return "l2w";
    case Placement::kAnchor:
      return "anchor";
    case Placement::kPerFrame:
      return "perframe";
  }
  return "?";
}

PlacementDecision DecidePlacement(const Sim3Estimate& ransac, double inlier_conf,
                                  const std::optional<AnchorEstimate>& anchor, const PlacementOptions& o) {
  PlacementDecision d;
  d.gates = CheckGates(ransac, inlier_conf, o);
  std::string disagreement;
  if (d.gates.passed && anchor) {
    double rot = 0, ratio = 0;
    d.anchor_agrees = AnchorAgrees(ransac.dst_from_src, anchor->global_from_local, o, &rot, &ratio);
    if (!d.anchor_agrees)
      disagreement = StrCat("MAGMA and the anchor frame disagree (rotation ", rot, " deg, scale ratio ", ratio, ")");
  }
  if (d.gates.passed && d.anchor_agrees) {
    d.placement = Placement::kMagma;
    d.global_from_local = ransac.dst_from_src;
    d.reason = "MAGMA registration passed the gates";
  } else if (anchor) {
    d.placement = Placement::kAnchor;
    d.global_from_local = anchor->global_from_local;
    d.reason = StrCat("anchor frame: ", d.gates.passed ? disagreement : d.gates.failure);
  } else {
    d.placement = Placement::kPerFrame;
    d.reason = StrCat("per frame (no anchor): ", d.gates.failure);
  }
  return d;
}

std::vector<bool> TopRatioMask(const std::vector<double>& values, double ratio) {
  std::vector<bool> mask(values.size(), false);
  if (values.empty()) return mask;
  std::vector<double> sorted = values;
  std::sort(sorted.begin(), sorted.end());
  const double pos = (1.0 - ratio) * static_cast<double>(sorted.size() - 1);
  const std::size_t lo = static_cast<std::size_t>(std::floor(pos));
  const std::size_t hi = std::min(lo + 1, sorted.size() - 1);
  const double thr = sorted[lo] + (pos - static_cast<double>(lo)) * (sorted[hi] - sorted[lo]);
  for (std::size_t i = 0; i < values.size(); ++i) mask[i] = values[i] >= thr;
  return mask;
}

double MultiviewScale(const std::vector<const std::vector<Eigen::Vector3f>*>& points,
                      const std::vector<const std::vector<bool>*>& valid) {
  MAGIST3R_CHECK(points.size() == valid.size(), "MultiviewScale sizes");
  double sum = 0, count = 0;
  for (std::size_t v = 0; v < points.size(); ++v) {
    for (std::size_t i = 0; i < points[v]->size(); ++i) {
      if (!(*valid[v])[i]) continue;
      sum += (*points[v])[i].norm();
      count += 1;
    }
  }
  return std::max(sum / (count + 1e-8), 1e-8);
}

}  // namespace magist3r::official
