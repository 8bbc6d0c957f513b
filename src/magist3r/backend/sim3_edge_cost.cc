#include "magist3r/backend/sim3_edge_cost.h"

#include <Eigen/Eigenvalues>
#include <cmath>

namespace magist3r {
namespace {
// A trial step can leave a block non-finite or with a scale exp() cannot
// hold; such an evaluation fails (Ceres then rejects the step).
bool ValidBlock(const double* p) {
  for (int i = 0; i < kSim3ParameterSize; ++i) {
    if (!std::isfinite(p[i])) return false;
  }
  return std::abs(p[7]) < 300.0 && Eigen::Map<const Eigen::Vector4d>(p + 3).norm() > 1e-12;
}
}  // namespace

Matrix7d SqrtInformation(const Matrix7d& information) {
  const Matrix7d sym = 0.5 * (information + information.transpose());
  Eigen::SelfAdjointEigenSolver<Matrix7d> es(sym);
  const Vector7d sqrt_values = es.eigenvalues().cwiseMax(0.0).cwiseSqrt();
  return sqrt_values.asDiagonal() * es.eigenvectors().transpose();
}

Vector7d Sim3EdgeError(const Sim3d& world_from_target, const Sim3d& world_from_source,
                       const Sim3d& target_from_source) {
  return Sim3Log(target_from_source.Inverse() * world_from_target.Inverse() * world_from_source);
}

Sim3EdgeCost::TangentEvaluation Sim3EdgeCost::EvaluateTangent(
    const Sim3d& world_from_target, const Sim3d& world_from_source) const {
  const Vector7d e =
      Sim3Log(source_from_target_meas_ * world_from_target.Inverse() * world_from_source);
  TangentEvaluation out;
  out.residual = sqrt_information_ * e;
  // Source: E * Exp(d) -> de = Jr^-1(e) d.
  const Matrix7d LJ = sqrt_information_ * Sim3RightJacobianInverse(e);
  out.d_source = LJ;
  // Target: Exp(-Ad(meas^-1) d) E -> de = -Jl^-1(e) Ad(meas^-1) d, and
  // Jl^-1(e) = Jr^-1(e) Ad(E^-1), E^-1 meas^-1 = T_source^-1 T_target.
  out.d_target = -LJ * Sim3Adjoint(world_from_source.Inverse() * world_from_target);
  return out;
}

bool Sim3EdgeCost::Evaluate(double const* const* parameters, double* residuals,
                            double** jacobians) const {
  if (!ValidBlock(parameters[0]) || !ValidBlock(parameters[1])) return false;
  const Sim3d world_from_target = Sim3FromParameters(parameters[0]);
  const Sim3d world_from_source = Sim3FromParameters(parameters[1]);
  Eigen::Map<Vector7d> r(residuals);
  if (jacobians == nullptr || (jacobians[0] == nullptr && jacobians[1] == nullptr)) {
    r = sqrt_information_ *
        Sim3Log(source_from_target_meas_ * world_from_target.Inverse() * world_from_source);
    return true;
  }
  const TangentEvaluation t = EvaluateTangent(world_from_target, world_from_source);
  r = t.residual;
  using Jacobian = Eigen::Matrix<double, 7, kSim3ParameterSize, Eigen::RowMajor>;
  if (jacobians[0] != nullptr) {
    Eigen::Map<Jacobian> J(jacobians[0]);
    J = t.d_target * Sim3TangentFromParameters(parameters[0]);
  }
  if (jacobians[1] != nullptr) {
    Eigen::Map<Jacobian> J(jacobians[1]);
    J = t.d_source * Sim3TangentFromParameters(parameters[1]);
  }
  return true;
}

}  // namespace magist3r
