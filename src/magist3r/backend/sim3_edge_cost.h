// The cost of one pose-graph edge: a measured target_from_source (Sim(3))
// between two nodes stored as world_from_node parameter blocks
// (backend/sim3_manifold.h). The residual is
//     r = L * Log(meas^-1 * T_target^-1 * T_source)        (R^7, [rho, phi, sigma])
// with L^T L = information (the information of meas in its right-perturbation
// tangent, as alignment/ produces it). Analytic Jacobians (geometry/lie.h):
//     dr/d d_source = L Jr^-1(e),   dr/d d_target = -L Jr^-1(e) Ad(T_source^-1 T_target)
// for right perturbations T <- T * Exp(d), lifted to the 8 parameters with
// Sim3TangentFromParameters.
#pragma once

#include <ceres/sized_cost_function.h>

#include <Eigen/Core>

#include "magist3r/backend/sim3_manifold.h"
#include "magist3r/geometry/lie.h"

namespace magist3r {

// A square root L (L^T L = information) of a symmetric positive semi-definite
// information matrix, from its eigen decomposition (negative round-off
// eigenvalues are clamped to 0). The caller validates the matrix.
Matrix7d SqrtInformation(const Matrix7d& information);

// The unwhitened residual Log(meas^-1 * world_from_target^-1 * world_from_source).
Vector7d Sim3EdgeError(const Sim3d& world_from_target, const Sim3d& world_from_source,
                       const Sim3d& target_from_source);

// Parameter blocks: [world_from_target, world_from_source], 8 doubles each.
class Sim3EdgeCost : public ceres::SizedCostFunction<7, kSim3ParameterSize, kSim3ParameterSize> {
 public:
  Sim3EdgeCost(const Sim3d& target_from_source, const Matrix7d& sqrt_information)
      : source_from_target_meas_(target_from_source.Inverse()),
        sqrt_information_(sqrt_information) {}

  bool Evaluate(double const* const* parameters, double* residuals,
                double** jacobians) const override;

  // The whitened residual and its Jacobians with respect to the right
  // perturbations of target and source (tangent space, 7x7 each; for tests).
  struct TangentEvaluation {
    Vector7d residual;
    Matrix7d d_target;
    Matrix7d d_source;
  };
  TangentEvaluation EvaluateTangent(const Sim3d& world_from_target,
                                    const Sim3d& world_from_source) const;

 private:
  Sim3d source_from_target_meas_;  // meas^-1
  Matrix7d sqrt_information_;
};

}  // namespace magist3r
