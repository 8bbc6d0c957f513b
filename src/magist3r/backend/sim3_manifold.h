// Parameter blocks of pose-graph nodes and their Ceres manifold.
//
// A node world_from_node (Sim(3)) is stored in 8 doubles:
//     [tx, ty, tz, qx, qy, qz, qw, log_scale]
// (translation, unit quaternion in Eigen's storage order, log of the scale).
// The manifold moves it by a right perturbation, as geometry/lie.h does:
//     Plus(x, d) = x * Exp(d),   Minus(y, x) = Log(x^-1 * y),
// with d = [rho, phi, sigma] (7) for a Sim(3) node, or d = [rho, phi] (6)
// with sigma = 0 for a metric (SE(3)) node, whose scale Plus never changes.
#pragma once

#include <ceres/manifold.h>

#include <Eigen/Core>

#include "magist3r/geometry/sim3d.h"

namespace magist3r {

inline constexpr int kSim3ParameterSize = 8;

// Sim3d <-> parameter block (the scale must be positive).
void Sim3ToParameters(const Sim3d& t, double* parameters);
Sim3d Sim3FromParameters(const double* parameters);

// The 7x8 matrix M = d Log(x^-1 * y) / d y at y = x (the Sim(3) manifold's
// MinusJacobian). M * PlusJacobian(x) = I (7x7), so a Jacobian J_tangent with
// respect to the right perturbation lifts to the parameters Ceres asks for as
// J_parameters = J_tangent * M, and Ceres' J_parameters * PlusJacobian gives
// back J_tangent exactly.
Eigen::Matrix<double, 7, kSim3ParameterSize, Eigen::RowMajor> Sim3TangentFromParameters(
    const double* x);

class Sim3Manifold : public ceres::Manifold {
 public:
  // fixed_scale: the SE(3) variant (tangent size 6, scale held).
  explicit Sim3Manifold(bool fixed_scale = false) : fixed_scale_(fixed_scale) {}

  int AmbientSize() const override { return kSim3ParameterSize; }
  int TangentSize() const override { return fixed_scale_ ? 6 : 7; }
  bool Plus(const double* x, const double* delta, double* x_plus_delta) const override;
  bool PlusJacobian(const double* x, double* jacobian) const override;
  bool Minus(const double* y, const double* x, double* y_minus_x) const override;
  bool MinusJacobian(const double* x, double* jacobian) const override;

  bool fixed_scale() const { return fixed_scale_; }

 private:
  bool fixed_scale_;
};

}  // namespace magist3r
