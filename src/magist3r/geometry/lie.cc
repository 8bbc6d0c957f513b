#include "magist3r/geometry/lie.h"

#include <cmath>

#include <Eigen/LU>
#include <unsupported/Eigen/MatrixFunctions>

#include "magist3r/util/check.h"

namespace magist3r {
namespace {

// Below this angle the closed forms with 1/theta^k are replaced by Taylor
// series (kept to theta^4; the next term is below 1e-16 relative here).
constexpr double kSmallAngle = 1e-2;

// (1 - cos t) / t^2
double CoefA(double t) {
  const double t2 = t * t;
  if (t < kSmallAngle) return 0.5 - t2 / 24.0 + t2 * t2 / 720.0;
  const double s = std::sin(0.5 * t);
  return 2.0 * s * s / t2;
}
// (t - sin t) / t^3
double CoefB(double t) {
  const double t2 = t * t;
  if (t < kSmallAngle) return 1.0 / 6.0 - t2 / 120.0 + t2 * t2 / 5040.0;
  return (t - std::sin(t)) / (t2 * t);
}
// 1/t^2 - (1 + cos t) / (2 t sin t)
double CoefInvJ(double t) {
  const double t2 = t * t;
  if (t < kSmallAngle) return 1.0 / 12.0 + t2 / 720.0 + t2 * t2 / 30240.0;
  return 1.0 / t2 - (1.0 + std::cos(t)) / (2.0 * t * std::sin(t));
}

// int_0^1 exp(s u) u^n du.
double ExpMoment(double s, int n) {
  if (std::abs(s) < 2.0) {
    // sum_k s^k / (k! (k + n + 1)); 40 terms: 2^40 / 40! < 1e-35.
    double term = 1.0, sum = 0.0;
    for (int k = 0; k < 40; ++k) {
      sum += term / (k + n + 1);
      term *= s / (k + 1);
    }
    return sum;
  }
  // Recurrence I_n = (e^s - n I_{n-1}) / s, I_0 = (e^s - 1) / s; errors grow by at most
  // prod(k / |s|) <= 6!/2^6 for |s| >= 2 and the n <= 6 used here.
  const double es = std::exp(s);
  double I = std::expm1(s) / s;
  for (int k = 1; k <= n; ++k) I = (es - k * I) / s;
  return I;
}

// The V matrix of Sim(3): int_0^1 e^{sigma u} Exp(u phi) du, so that
// t = V rho.
Eigen::Matrix3d Sim3V(const Eigen::Vector3d& phi, double sigma) {
  const double theta = phi.norm();
  const Eigen::Matrix3d K = Hat(phi);
  const Eigen::Matrix3d K2 = K * K;
  double A, B, C;
  C = ExpMoment(sigma, 0);
  if (theta < kSmallAngle) {
    // sin(u t)/t = u - u^3 t^2 / 6 + u^5 t^4 / 120 ; (1 - cos(u t))/t^2 = u^2/2 - u^4 t^2/24 + ...
    const double t2 = theta * theta;
    A = ExpMoment(sigma, 1) - t2 / 6.0 * ExpMoment(sigma, 3) + t2 * t2 / 120.0 * ExpMoment(sigma, 5);
    B = 0.5 * ExpMoment(sigma, 2) - t2 / 24.0 * ExpMoment(sigma, 4) +
        t2 * t2 / 720.0 * ExpMoment(sigma, 6);
  } else {
    const double es = std::exp(sigma);
    const double a = es * std::sin(theta);
    const double b = es * std::cos(theta);
    const double c = theta * theta + sigma * sigma;
    // int e^{su} sin(tu) du = (a s + (1 - b) t) / c ; int e^{su} cos(tu) du = (b s + a t - s) / c
    A = (a * sigma + (1.0 - b) * theta) / (theta * c);
    B = (C - ((b - 1.0) * sigma + a * theta) / c) / (theta * theta);
  }
  return C * Eigen::Matrix3d::Identity() + A * K + B * K2;
}

}  // namespace

// ---------------------------------------------------------------- SO(3)

Eigen::Matrix3d Hat(const Eigen::Vector3d& v) {
  Eigen::Matrix3d m;
  m << 0, -v.z(), v.y(), v.z(), 0, -v.x(), -v.y(), v.x(), 0;
  return m;
}

Eigen::Vector3d Vee(const Eigen::Matrix3d& m) {
  return 0.5 * Eigen::Vector3d(m(2, 1) - m(1, 2), m(0, 2) - m(2, 0), m(1, 0) - m(0, 1));
}

Eigen::Quaterniond SO3Exp(const Eigen::Vector3d& phi) {
  const double theta = phi.norm();
  double k;  // sin(theta/2) / theta
  if (theta < 1e-6) {
    k = 0.5 - theta * theta / 48.0;
  } else {
    k = std::sin(0.5 * theta) / theta;
  }
  Eigen::Quaterniond q(std::cos(0.5 * theta), k * phi.x(), k * phi.y(), k * phi.z());
  return q.normalized();
}

Eigen::Vector3d SO3Log(const Eigen::Quaterniond& q_in) {
  Eigen::Quaterniond q = q_in.normalized();
  if (q.w() < 0) q.coeffs() = -q.coeffs();
  const Eigen::Vector3d v = q.vec();
  const double n = v.norm();
  double k;  // theta / n
  if (n < 1e-6) {
    // 2 atan(n/w) / n = 2/w (1 - (n/w)^2 / 3)
    const double x2 = (n / q.w()) * (n / q.w());
    k = 2.0 / q.w() * (1.0 - x2 / 3.0);
  } else {
    k = 2.0 * std::atan2(n, q.w()) / n;
  }
  return k * v;
}

Eigen::Vector3d SO3Log(const Eigen::Matrix3d& R) { return SO3Log(Eigen::Quaterniond(R)); }

Eigen::Matrix3d SO3LeftJacobian(const Eigen::Vector3d& phi) {
  const double t = phi.norm();
  const Eigen::Matrix3d K = Hat(phi);
  return Eigen::Matrix3d::Identity() + CoefA(t) * K + CoefB(t) * K * K;
}

Eigen::Matrix3d SO3RightJacobian(const Eigen::Vector3d& phi) { return SO3LeftJacobian(-phi); }

Eigen::Matrix3d SO3LeftJacobianInverse(const Eigen::Vector3d& phi) {
  const double t = phi.norm();
  const Eigen::Matrix3d K = Hat(phi);
  return Eigen::Matrix3d::Identity() - 0.5 * K + CoefInvJ(t) * K * K;
}

Eigen::Matrix3d SO3RightJacobianInverse(const Eigen::Vector3d& phi) {
  return SO3LeftJacobianInverse(-phi);
}

// ---------------------------------------------------------------- SE(3)

Eigen::Matrix4d SE3Hat(const Vector6d& xi) {
  Eigen::Matrix4d m = Eigen::Matrix4d::Zero();
  m.topLeftCorner<3, 3>() = Hat(xi.tail<3>());
  m.topRightCorner<3, 1>() = xi.head<3>();
  return m;
}

Vector6d SE3Vee(const Eigen::Matrix4d& m) {
  Vector6d xi;
  xi << m.topRightCorner<3, 1>(), Vee(m.topLeftCorner<3, 3>());
  return xi;
}

Rigid3d SE3Exp(const Vector6d& xi) {
  const Eigen::Vector3d phi = xi.tail<3>();
  return Rigid3d(SO3Exp(phi), SO3LeftJacobian(phi) * xi.head<3>());
}

Vector6d SE3Log(const Rigid3d& T) {
  const Eigen::Vector3d phi = SO3Log(T.rotation);
  Vector6d xi;
  xi << SO3LeftJacobianInverse(phi) * T.translation, phi;
  return xi;
}

Matrix6d SE3Adjoint(const Rigid3d& T) {
  const Eigen::Matrix3d R = T.RotationMatrix();
  Matrix6d A = Matrix6d::Zero();
  A.topLeftCorner<3, 3>() = R;
  A.topRightCorner<3, 3>() = Hat(T.translation) * R;
  A.bottomRightCorner<3, 3>() = R;
  return A;
}

Matrix6d SE3SmallAdjoint(const Vector6d& xi) {
  Matrix6d a = Matrix6d::Zero();
  const Eigen::Matrix3d P = Hat(xi.tail<3>());
  a.topLeftCorner<3, 3>() = P;
  a.topRightCorner<3, 3>() = Hat(xi.head<3>());
  a.bottomRightCorner<3, 3>() = P;
  return a;
}

namespace {
// Barfoot, "State Estimation for Robotics", eq. 7.86: the top-right block of
// the SE(3) left Jacobian.
Eigen::Matrix3d SE3Q(const Eigen::Vector3d& rho, const Eigen::Vector3d& phi) {
  const double t = phi.norm();
  const Eigen::Matrix3d P = Hat(phi), Rh = Hat(rho);
  const Eigen::Matrix3d PR = P * Rh, RP = Rh * P, PRP = P * Rh * P;
  double c1, c2, c3;
  if (t < kSmallAngle) {
    const double t2 = t * t;
    c1 = 1.0 / 6.0 - t2 / 120.0 + t2 * t2 / 5040.0;
    c2 = 1.0 / 24.0 - t2 / 720.0 + t2 * t2 / 40320.0;
    c3 = 1.0 / 120.0 - t2 / 2520.0 + t2 * t2 / 120960.0;
  } else {
    const double t2 = t * t, s = std::sin(t), c = std::cos(t);
    c1 = (t - s) / (t2 * t);
    c2 = (t2 + 2.0 * c - 2.0) / (2.0 * t2 * t2);
    c3 = (2.0 * t - 3.0 * s + t * c) / (2.0 * t2 * t2 * t);
  }
  return 0.5 * Rh + c1 * (PR + RP + PRP) + c2 * (P * PR + RP * P - 3.0 * PRP) +
         c3 * (PRP * P + P * PRP);
}
}  // namespace

Matrix6d SE3LeftJacobian(const Vector6d& xi) {
  const Eigen::Vector3d rho = xi.head<3>(), phi = xi.tail<3>();
  const Eigen::Matrix3d J = SO3LeftJacobian(phi);
  Matrix6d out = Matrix6d::Zero();
  out.topLeftCorner<3, 3>() = J;
  out.bottomRightCorner<3, 3>() = J;
  out.topRightCorner<3, 3>() = SE3Q(rho, phi);
  return out;
}

Matrix6d SE3RightJacobian(const Vector6d& xi) { return SE3LeftJacobian(-xi); }

Matrix6d SE3LeftJacobianInverse(const Vector6d& xi) {
  const Eigen::Vector3d rho = xi.head<3>(), phi = xi.tail<3>();
  const Eigen::Matrix3d Ji = SO3LeftJacobianInverse(phi);
  Matrix6d out = Matrix6d::Zero();
  out.topLeftCorner<3, 3>() = Ji;
  out.bottomRightCorner<3, 3>() = Ji;
  out.topRightCorner<3, 3>() = -Ji * SE3Q(rho, phi) * Ji;
  return out;
}

Matrix6d SE3RightJacobianInverse(const Vector6d& xi) { return SE3LeftJacobianInverse(-xi); }

// ---------------------------------------------------------------- Sim(3)

Eigen::Matrix4d Sim3Hat(const Vector7d& xi) {
  Eigen::Matrix4d m = Eigen::Matrix4d::Zero();
  m.topLeftCorner<3, 3>() = Hat(xi.segment<3>(3)) + xi(6) * Eigen::Matrix3d::Identity();
  m.topRightCorner<3, 1>() = xi.head<3>();
  return m;
}

Vector7d Sim3Vee(const Eigen::Matrix4d& m) {
  Vector7d xi;
  const Eigen::Matrix3d A = m.topLeftCorner<3, 3>();
  xi << m.topRightCorner<3, 1>(), Vee(A), A.trace() / 3.0;
  return xi;
}

Sim3d Sim3Exp(const Vector7d& xi) {
  const Eigen::Vector3d phi = xi.segment<3>(3);
  const double sigma = xi(6);
  return Sim3d(std::exp(sigma), SO3Exp(phi), Sim3V(phi, sigma) * xi.head<3>());
}

Vector7d Sim3Log(const Sim3d& T) {
  MAGIST3R_CHECK(T.scale > 0 && std::isfinite(T.scale), "Sim3Log needs a positive scale, got ",
                 T.scale);
  const Eigen::Vector3d phi = SO3Log(T.rotation);
  const double sigma = std::log(T.scale);
  Vector7d xi;
  xi << Sim3V(phi, sigma).partialPivLu().solve(T.translation), phi, sigma;
  return xi;
}

Matrix7d Sim3Adjoint(const Sim3d& T) {
  const Eigen::Matrix3d R = T.RotationMatrix();
  Matrix7d A = Matrix7d::Zero();
  A.block<3, 3>(0, 0) = T.scale * R;
  A.block<3, 3>(0, 3) = Hat(T.translation) * R;
  A.block<3, 1>(0, 6) = -T.translation;
  A.block<3, 3>(3, 3) = R;
  A(6, 6) = 1.0;
  return A;
}

Matrix7d Sim3SmallAdjoint(const Vector7d& xi) {
  Matrix7d a = Matrix7d::Zero();
  const Eigen::Matrix3d P = Hat(xi.segment<3>(3));
  a.block<3, 3>(0, 0) = P + xi(6) * Eigen::Matrix3d::Identity();
  a.block<3, 3>(0, 3) = Hat(xi.head<3>());
  a.block<3, 1>(0, 6) = -xi.head<3>();
  a.block<3, 3>(3, 3) = P;
  return a;
}

Matrix7d Sim3LeftJacobian(const Vector7d& xi) {
  const Matrix7d ad = Sim3SmallAdjoint(xi);
  // Small arguments (pose-graph residuals): the series sum_n ad^n / (n+1)!
  // directly; with ||ad||_inf < 0.5 a term below 1e-17 comes within ~15 terms.
  const double norm = ad.cwiseAbs().rowwise().sum().maxCoeff();
  if (norm < 0.5) {
    Matrix7d J = Matrix7d::Identity(), term = Matrix7d::Identity();
    for (int k = 1; k < 30; ++k) {
      term = term * ad / (k + 1);
      J += term;
      if (term.cwiseAbs().maxCoeff() < 1e-17) break;
    }
    return J;
  }
  // expm([[A, I], [0, 0]]) = [[expm(A), sum_n A^n / (n+1)!], [0, I]].
  Eigen::Matrix<double, 14, 14> M = Eigen::Matrix<double, 14, 14>::Zero();
  M.topLeftCorner<7, 7>() = ad;
  M.topRightCorner<7, 7>() = Matrix7d::Identity();
  const Eigen::Matrix<double, 14, 14> E = M.exp();
  return E.topRightCorner<7, 7>();
}

Matrix7d Sim3RightJacobian(const Vector7d& xi) { return Sim3LeftJacobian(-xi); }

Matrix7d Sim3LeftJacobianInverse(const Vector7d& xi) {
  return Sim3LeftJacobian(xi).partialPivLu().inverse();
}

Matrix7d Sim3RightJacobianInverse(const Vector7d& xi) {
  return Sim3LeftJacobian(-xi).partialPivLu().inverse();
}

Sim3RelativeResidual Sim3RelativeError(const Sim3d& a, const Sim3d& b, const Sim3d& meas) {
  const Sim3d meas_inv = meas.Inverse();
  Sim3RelativeResidual out;
  out.residual = Sim3Log(meas_inv * a.Inverse() * b);
  // b <- b Exp(db): E Exp(db)          -> d r = Jr^-1(r) db
  // a <- a Exp(da): Exp(-Ad(m^-1) da) E -> d r = -Jl^-1(r) Ad(m^-1) da
  out.d_b = Sim3RightJacobianInverse(out.residual);
  out.d_a = -Sim3LeftJacobianInverse(out.residual) * Sim3Adjoint(meas_inv);
  return out;
}

Rigid3d InterpolateGeodesic(const Rigid3d& a, const Rigid3d& b, double t) {
  return a * SE3Exp(t * SE3Log(a.Inverse() * b));
}

Sim3d InterpolateGeodesic(const Sim3d& a, const Sim3d& b, double t) {
  return a * Sim3Exp(t * Sim3Log(a.Inverse() * b));
}

}  // namespace magist3r
