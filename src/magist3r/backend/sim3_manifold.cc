#include "magist3r/backend/sim3_manifold.h"

#include <cmath>

#include "magist3r/geometry/lie.h"
#include "magist3r/util/check.h"

namespace magist3r {

void Sim3ToParameters(const Sim3d& t, double* p) {
  MAGIST3R_CHECK(t.scale > 0, "scale must be positive, got ", t.scale);
  const Eigen::Quaterniond q = t.rotation.normalized();
  p[0] = t.translation.x();
  p[1] = t.translation.y();
  p[2] = t.translation.z();
  p[3] = q.x();
  p[4] = q.y();
  p[5] = q.z();
  p[6] = q.w();
  p[7] = std::log(t.scale);
}

Sim3d Sim3FromParameters(const double* p) {
  // Quaterniond(w, x, y, z); Sim3d normalises it.
  return Sim3d(std::exp(p[7]), Eigen::Quaterniond(p[6], p[3], p[4], p[5]),
               Eigen::Vector3d(p[0], p[1], p[2]));
}

Eigen::Matrix<double, 7, kSim3ParameterSize, Eigen::RowMajor> Sim3TangentFromParameters(
    const double* x) {
  const Sim3d t = Sim3FromParameters(x);
  const Eigen::Quaterniond& q = t.rotation;
  const Eigen::Vector3d qv = q.vec();
  Eigen::Matrix<double, 7, kSim3ParameterSize, Eigen::RowMajor> m;
  m.setZero();
  // rho = R^T (t_y - t_x) / s to first order.
  m.block<3, 3>(0, 0) = t.RotationMatrix().transpose() / t.scale;
  // phi = 2 vec(q_x^* q_y) to first order.
  m.block<3, 3>(3, 3) = 2.0 * (q.w() * Eigen::Matrix3d::Identity() - Hat(qv));
  m.block<3, 1>(3, 6) = -2.0 * qv;
  // sigma = log s_y - log s_x.
  m(6, 7) = 1.0;
  return m;
}

bool Sim3Manifold::Plus(const double* x, const double* delta, double* x_plus_delta) const {
  Vector7d d;
  d.head<6>() = Eigen::Map<const Vector6d>(delta);
  d(6) = fixed_scale_ ? 0.0 : delta[6];
  // Written out rather than through Sim3ToParameters: Ceres also applies
  // huge steps (Plus(x, -gradient) for its convergence test), which must
  // not fail; a result that is not finite is rejected when the edge cost
  // evaluates it. The log-scale is added directly (exact for metric nodes).
  const Sim3d y = Sim3FromParameters(x) * Sim3Exp(d);
  const Eigen::Quaterniond q = y.rotation.normalized();
  x_plus_delta[0] = y.translation.x();
  x_plus_delta[1] = y.translation.y();
  x_plus_delta[2] = y.translation.z();
  x_plus_delta[3] = q.x();
  x_plus_delta[4] = q.y();
  x_plus_delta[5] = q.z();
  x_plus_delta[6] = q.w();
  x_plus_delta[7] = x[7] + d(6);
  return true;
}

bool Sim3Manifold::PlusJacobian(const double* x, double* jacobian) const {
  // d (x * Exp(d)) / d d at d = 0, 8 x TangentSize(), row-major.
  const int n = TangentSize();
  Eigen::Map<Eigen::Matrix<double, kSim3ParameterSize, Eigen::Dynamic, Eigen::RowMajor>> J(
      jacobian, kSim3ParameterSize, n);
  J.setZero();
  const Sim3d t = Sim3FromParameters(x);
  const Eigen::Quaterniond& q = t.rotation;
  // t' = t + s R rho.
  J.block<3, 3>(0, 0) = t.scale * t.RotationMatrix();
  // q' = q * [phi / 2, 1].
  J.block<3, 3>(3, 3) = 0.5 * (q.w() * Eigen::Matrix3d::Identity() + Hat(q.vec()));
  J.block<1, 3>(6, 3) = -0.5 * q.vec().transpose();
  if (!fixed_scale_) J(7, 6) = 1.0;
  return true;
}

bool Sim3Manifold::Minus(const double* y, const double* x, double* y_minus_x) const {
  const Vector7d d = Sim3Log(Sim3FromParameters(x).Inverse() * Sim3FromParameters(y));
  for (int i = 0; i < TangentSize(); ++i) y_minus_x[i] = d(i);
  return true;
}

bool Sim3Manifold::MinusJacobian(const double* x, double* jacobian) const {
  const int n = TangentSize();
  Eigen::Map<Eigen::Matrix<double, Eigen::Dynamic, kSim3ParameterSize, Eigen::RowMajor>> J(
      jacobian, n, kSim3ParameterSize);
  J = Sim3TangentFromParameters(x).topRows(n);
  return true;
}

}  // namespace magist3r
