// Least-squares alignment of point correspondences (Umeyama 1991), weighted,
// for Sim(3) (with scale) and SE(3) (rigid), and a robust variant (iteratively
// reweighted least squares with a Huber kernel).
//
// Naming: the estimate is `dst_from_src`, minimising
//     sum_i w_i |dst_i - dst_from_src * src_i|^2.
// Degenerate input (fewer than 3 points, fewer than 3 positive weights, src or
// dst collinear/coincident so that the rotation is not unique, non-finite
// values) is reported with success = false and a reason, never thrown: it is
// data, not a user error (RANSAC samples hit it routinely).
#pragma once

#include <limits>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "magist3r/geometry/rigid3d.h"
#include "magist3r/geometry/sim3d.h"

namespace magist3r {

template <typename Transform>
struct Alignment {
  bool success = false;
  // Why the estimate failed (empty on success).
  std::string failure;
  Transform dst_from_src;
  // sqrt(sum_i w_i r_i^2 / sum_i w_i), r_i = |dst_i - dst_from_src * src_i|.
  double rms_residual = std::numeric_limits<double>::infinity();
  // Correspondences with a positive weight.
  int num_points = 0;

  explicit operator bool() const { return success; }
};
using Sim3Alignment = Alignment<Sim3d>;
using Rigid3Alignment = Alignment<Rigid3d>;

// `weights` empty means all ones; otherwise the same length as src (>= 0,
// finite). src and dst must have the same length (a programming error
// otherwise).
Sim3Alignment EstimateSim3(const std::vector<Eigen::Vector3d>& src,
                           const std::vector<Eigen::Vector3d>& dst,
                           const std::vector<double>& weights = {});
Rigid3Alignment EstimateRigid3(const std::vector<Eigen::Vector3d>& src,
                               const std::vector<Eigen::Vector3d>& dst,
                               const std::vector<double>& weights = {});

// |dst_i - dst_from_src * src_i| for every i.
std::vector<double> AlignmentResiduals(const Sim3d& dst_from_src,
                                       const std::vector<Eigen::Vector3d>& src,
                                       const std::vector<Eigen::Vector3d>& dst);
std::vector<double> AlignmentResiduals(const Rigid3d& dst_from_src,
                                       const std::vector<Eigen::Vector3d>& src,
                                       const std::vector<Eigen::Vector3d>& dst);

struct RobustAlignmentOptions {
  // Huber threshold on the residual |dst - T src|, in the units of dst: below
  // it a correspondence has full weight, above it weight threshold / residual.
  double huber_threshold = 0.05;
  // Maximum number of reweighting rounds after the initial least-squares fit.
  int max_iterations = 50;
  // Stops when no robust weight changes by more than this between rounds.
  double weight_tolerance = 1e-9;

  // Throws magist3r::Error naming the bad field.
  void Check() const;
};

// rms_residual (inherited) is over all correspondences with the input
// weights, outliers included.
template <typename Transform>
struct RobustAlignment : Alignment<Transform> {
  // Final Huber weight of each correspondence, in [0, 1] (0 where the input
  // weight is 0); the weights used in the last fit are these times the input
  // weights.
  std::vector<double> robust_weights;
  // Residual of each correspondence under the final estimate.
  std::vector<double> residuals;
  // Correspondences with residual <= huber_threshold (and positive weight).
  int num_inliers = 0;
  // Reweighting rounds run.
  int iterations = 0;
};
using RobustSim3Alignment = RobustAlignment<Sim3d>;
using RobustRigid3Alignment = RobustAlignment<Rigid3d>;

// The initial estimate is the plain (weighted) least-squares fit, so gross
// outliers in large numbers can pull it into a wrong basin: use RANSAC
// (ransac.h) first when outliers may dominate.
RobustSim3Alignment EstimateSim3Robust(const std::vector<Eigen::Vector3d>& src,
                                       const std::vector<Eigen::Vector3d>& dst,
                                       const RobustAlignmentOptions& options = {},
                                       const std::vector<double>& weights = {});
RobustRigid3Alignment EstimateRigid3Robust(const std::vector<Eigen::Vector3d>& src,
                                           const std::vector<Eigen::Vector3d>& dst,
                                           const RobustAlignmentOptions& options = {},
                                           const std::vector<double>& weights = {});

}  // namespace magist3r
