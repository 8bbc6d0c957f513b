// Generic RANSAC with MSAC scoring, adaptive iteration count and local
// optimisation (re-estimation on the inliers of each new best model), plus
// Sim(3)/SE(3) estimators for 3D point correspondences (Umeyama).
//
// An Estimator provides:
//   using Sample = ...;  using Model = ...;
//   static constexpr int kMinNumSamples = ...;
//   std::vector<Model> Estimate(const std::vector<Sample>& samples) const;
//       // from kMinNumSamples samples; empty if degenerate
//   void Residuals(const Model& model, const std::vector<Sample>& data,
//                  std::vector<double>* residuals) const;
// and optionally
//   std::vector<Model> EstimateNonMinimal(const std::vector<Sample>& samples) const;
//       // least squares on many samples, used by local optimisation
//       // (Estimate is used when it is missing)
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <numeric>
#include <random>
#include <vector>

#include <Eigen/Core>

#include "magist3r/geometry/rigid3d.h"
#include "magist3r/geometry/sim3d.h"

namespace magist3r {

struct RansacOptions {
  // Inlier threshold on the estimator's residual (for point estimators: the
  // distance |dst - T src| in the units of dst).
  double max_error = 0.05;
  // Probability of drawing at least one all-inlier sample, for the adaptive
  // stopping rule; in (0, 1).
  double confidence = 0.999;
  // Iterations run at least / at most (min <= max).
  int min_iterations = 10;
  int max_iterations = 1000;
  // Seed of the sampler (results are deterministic for a given seed).
  std::uint64_t seed = 0;
  // Re-estimate on the inliers of each new best model (LO-RANSAC) and of the
  // final model.
  bool local_optimization = true;
  // Maximum re-estimation rounds per local optimisation.
  int local_optimization_iterations = 5;

  // Throws magist3r::Error naming the bad field.
  void Check() const;
};

template <typename Model>
struct RansacResult {
  // False when no sample gave a model (too little data or all degenerate).
  bool success = false;
  Model model;
  // 1 for inliers (residual <= max_error) of `model`, per datum.
  std::vector<char> inlier_mask;
  int num_inliers = 0;
  int num_iterations = 0;
  // MSAC cost of `model`: sum_i min(r_i^2, max_error^2).
  double cost = std::numeric_limits<double>::infinity();

  double InlierRatio() const {
    return inlier_mask.empty() ? 0.0 : static_cast<double>(num_inliers) / inlier_mask.size();
  }
};

// Number of iterations needed so that, with inlier ratio `inlier_ratio`, a
// sample of `sample_size` is all inliers with probability `confidence`.
int RansacRequiredIterations(double inlier_ratio, int sample_size, double confidence,
                             int max_iterations);

template <typename Estimator>
class RANSAC {
 public:
  using Sample = typename Estimator::Sample;
  using Model = typename Estimator::Model;

  explicit RANSAC(const RansacOptions& options, Estimator estimator = Estimator())
      : options_(options), estimator_(std::move(estimator)) {
    options_.Check();
  }

  RansacResult<Model> Estimate(const std::vector<Sample>& data) const {
    RansacResult<Model> best;
    const int k = Estimator::kMinNumSamples;
    const int n = static_cast<int>(data.size());
    best.inlier_mask.assign(data.size(), 0);
    if (n < k) return best;

    std::mt19937_64 rng(options_.seed);
    std::vector<int> indices(n);
    std::iota(indices.begin(), indices.end(), 0);
    std::vector<Sample> subset(k);
    std::vector<double> residuals;
    int needed = options_.max_iterations;
    int it = 0;
    for (; it < options_.max_iterations && (it < options_.min_iterations || it < needed); ++it) {
      // Partial Fisher-Yates: the first k entries become a uniform sample.
      for (int j = 0; j < k; ++j) {
        std::uniform_int_distribution<int> pick(j, n - 1);
        std::swap(indices[j], indices[pick(rng)]);
        subset[j] = data[indices[j]];
      }
      for (const Model& model : estimator_.Estimate(subset)) {
        double cost = Score(model, data, &residuals);
        if (cost >= best.cost) continue;
        Model m = model;
        if (options_.local_optimization) LocalOptimize(data, &m, &cost, &residuals);
        best.success = true;
        best.model = m;
        best.cost = cost;
        const int inliers = CountInliers(residuals);
        needed = RansacRequiredIterations(static_cast<double>(inliers) / n, k,
                                          options_.confidence, options_.max_iterations);
      }
    }
    best.num_iterations = it;
    if (!best.success) return best;
    if (options_.local_optimization) {
      double cost = best.cost;
      LocalOptimize(data, &best.model, &cost, &residuals);
      best.cost = cost;
    }
    best.cost = Score(best.model, data, &residuals);
    best.num_inliers = 0;
    for (int i = 0; i < n; ++i) {
      best.inlier_mask[i] = residuals[i] <= options_.max_error ? 1 : 0;
      best.num_inliers += best.inlier_mask[i];
    }
    return best;
  }

  const RansacOptions& options() const { return options_; }

 private:
  double Score(const Model& model, const std::vector<Sample>& data,
               std::vector<double>* residuals) const {
    estimator_.Residuals(model, data, residuals);
    const double t2 = options_.max_error * options_.max_error;
    double cost = 0;
    for (double r : *residuals) cost += std::isfinite(r) ? std::min(r * r, t2) : t2;
    return cost;
  }

  int CountInliers(const std::vector<double>& residuals) const {
    int c = 0;
    for (double r : residuals) c += r <= options_.max_error;
    return c;
  }

  std::vector<Model> NonMinimal(const std::vector<Sample>& samples) const {
    if constexpr (requires(const Estimator& e, const std::vector<Sample>& s) {
                    e.EstimateNonMinimal(s);
                  }) {
      return estimator_.EstimateNonMinimal(samples);
    } else {
      return estimator_.Estimate(samples);
    }
  }

  // Re-estimates on the inliers of *model while the cost decreases. On entry
  // *residuals are those of *model; on exit those of the returned model.
  void LocalOptimize(const std::vector<Sample>& data, Model* model, double* cost,
                     std::vector<double>* residuals) const {
    std::vector<Sample> inliers;
    std::vector<double> trial_residuals;
    for (int round = 0; round < options_.local_optimization_iterations; ++round) {
      inliers.clear();
      for (std::size_t i = 0; i < data.size(); ++i)
        if ((*residuals)[i] <= options_.max_error) inliers.push_back(data[i]);
      if (static_cast<int>(inliers.size()) <= Estimator::kMinNumSamples) return;
      bool improved = false;
      for (const Model& candidate : NonMinimal(inliers)) {
        const double c = Score(candidate, data, &trial_residuals);
        if (c < *cost) {
          *cost = c;
          *model = candidate;
          residuals->swap(trial_residuals);
          improved = true;
        }
      }
      if (!improved) return;
    }
  }

  RansacOptions options_;
  Estimator estimator_;
};

// ------------------------------------------------- point-correspondence estimators

struct PointCorrespondence {
  Eigen::Vector3d src;
  Eigen::Vector3d dst;
};

// dst ~ Sim3 * src, minimal sample of 3 (Umeyama), residual |dst - T src|.
struct Sim3PointEstimator {
  using Sample = PointCorrespondence;
  using Model = Sim3d;
  static constexpr int kMinNumSamples = 3;
  std::vector<Model> Estimate(const std::vector<Sample>& samples) const;
  void Residuals(const Model& model, const std::vector<Sample>& data,
                 std::vector<double>* residuals) const;
};

// dst ~ Rigid3 * src, minimal sample of 3 (Umeyama), residual |dst - T src|.
struct Rigid3PointEstimator {
  using Sample = PointCorrespondence;
  using Model = Rigid3d;
  static constexpr int kMinNumSamples = 3;
  std::vector<Model> Estimate(const std::vector<Sample>& samples) const;
  void Residuals(const Model& model, const std::vector<Sample>& data,
                 std::vector<double>* residuals) const;
};

// Convenience: RANSAC over zipped src/dst (same length).
RansacResult<Sim3d> EstimateSim3Ransac(const std::vector<Eigen::Vector3d>& src,
                                       const std::vector<Eigen::Vector3d>& dst,
                                       const RansacOptions& options = {});
RansacResult<Rigid3d> EstimateRigid3Ransac(const std::vector<Eigen::Vector3d>& src,
                                           const std::vector<Eigen::Vector3d>& dst,
                                           const RansacOptions& options = {});

}  // namespace magist3r
