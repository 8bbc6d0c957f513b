// Exponential and logarithm maps of SO(3), SE(3) and Sim(3), hat/vee, adjoints
// and Jacobians.
//
// Conventions (written once, used everywhere):
//  - Tangent vectors:
//      SO(3):  phi                      (3), rotation vector, angle = |phi|
//      SE(3):  xi = [rho, phi]          (6), rho = translation part
//      Sim(3): xi = [rho, phi, sigma]   (7), sigma = log(scale)
//  - Hat: SO(3) hat(phi) = [phi]_x (skew matrix); SE(3)/Sim(3) hat(xi) is the
//    4x4 matrix [[sigma*I + [phi]_x, rho], [0, 0]] (sigma = 0 for SE(3)), so
//    Exp(xi) = expm(hat(xi)) and Exp(xi) * p = s * R * p + t.
//  - Adjoint: T * Exp(xi) * T^-1 = Exp(Adjoint(T) * xi).
//  - Small adjoint: ad(a) * b = vee(hat(a) * hat(b) - hat(b) * hat(a)).
//  - Left Jacobian Jl(xi) = sum_n ad(xi)^n / (n+1)!, right Jr(xi) = Jl(-xi):
//        Exp(xi + d) ~= Exp(Jl(xi) d) * Exp(xi) ~= Exp(xi) * Exp(Jr(xi) d)
//        Log(Exp(d) * Exp(xi)) ~= xi + Jl^-1(xi) d
//        Log(Exp(xi) * Exp(d)) ~= xi + Jr^-1(xi) d
//  - Perturbations in a pose graph are right-multiplied: T <- T * Exp(d).
// Logs return the rotation angle in [0, pi]. Near angle 0 the closed forms
// switch to Taylor expansions (no division by small numbers).
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "magist3r/geometry/rigid3d.h"
#include "magist3r/geometry/sim3d.h"

namespace magist3r {

using Vector6d = Eigen::Matrix<double, 6, 1>;
using Vector7d = Eigen::Matrix<double, 7, 1>;
using Matrix6d = Eigen::Matrix<double, 6, 6>;
using Matrix7d = Eigen::Matrix<double, 7, 7>;

// ---------------------------------------------------------------- SO(3)
Eigen::Matrix3d Hat(const Eigen::Vector3d& phi);
// Inverse of Hat; reads the skew-symmetric part of m.
Eigen::Vector3d Vee(const Eigen::Matrix3d& m);

Eigen::Quaterniond SO3Exp(const Eigen::Vector3d& phi);
Eigen::Vector3d SO3Log(const Eigen::Quaterniond& q);
Eigen::Vector3d SO3Log(const Eigen::Matrix3d& R);

Eigen::Matrix3d SO3LeftJacobian(const Eigen::Vector3d& phi);
Eigen::Matrix3d SO3RightJacobian(const Eigen::Vector3d& phi);
// Closed forms; singular at angle 2*pi (never reached by SO3Log).
Eigen::Matrix3d SO3LeftJacobianInverse(const Eigen::Vector3d& phi);
Eigen::Matrix3d SO3RightJacobianInverse(const Eigen::Vector3d& phi);

// ---------------------------------------------------------------- SE(3)
Eigen::Matrix4d SE3Hat(const Vector6d& xi);
Vector6d SE3Vee(const Eigen::Matrix4d& m);
Rigid3d SE3Exp(const Vector6d& xi);
Vector6d SE3Log(const Rigid3d& T);
Matrix6d SE3Adjoint(const Rigid3d& T);
Matrix6d SE3SmallAdjoint(const Vector6d& xi);
// Closed form (Barfoot's Q block).
Matrix6d SE3LeftJacobian(const Vector6d& xi);
Matrix6d SE3RightJacobian(const Vector6d& xi);
Matrix6d SE3LeftJacobianInverse(const Vector6d& xi);
Matrix6d SE3RightJacobianInverse(const Vector6d& xi);

// ---------------------------------------------------------------- Sim(3)
Eigen::Matrix4d Sim3Hat(const Vector7d& xi);
Vector7d Sim3Vee(const Eigen::Matrix4d& m);
Sim3d Sim3Exp(const Vector7d& xi);
// Requires scale > 0.
Vector7d Sim3Log(const Sim3d& T);
Matrix7d Sim3Adjoint(const Sim3d& T);
Matrix7d Sim3SmallAdjoint(const Vector7d& xi);
// The series sum_n ad^n / (n+1)! for small arguments (||ad||_inf < 0.5),
// otherwise a block of the matrix exponential of [[ad, I], [0, 0]]; both
// accurate to ~1e-15.
Matrix7d Sim3LeftJacobian(const Vector7d& xi);
Matrix7d Sim3RightJacobian(const Vector7d& xi);
Matrix7d Sim3LeftJacobianInverse(const Vector7d& xi);
Matrix7d Sim3RightJacobianInverse(const Vector7d& xi);

// For pose-graph edges: the residual r = Log(meas^-1 * a^-1 * b) of a relative
// Sim(3) measurement meas ~ a^-1 * b, and its Jacobians with respect to right
// perturbations a <- a * Exp(da), b <- b * Exp(db) (first order, exact at the
// linearisation point).
struct Sim3RelativeResidual {
  Vector7d residual;
  Matrix7d d_a;  // d residual / d da
  Matrix7d d_b;  // d residual / d db
};
Sim3RelativeResidual Sim3RelativeError(const Sim3d& a, const Sim3d& b, const Sim3d& meas);

// Geodesic interpolation on SE(3) / Sim(3): a * Exp(t * Log(a^-1 * b)); t in
// [0, 1] gives a at 0 and b at 1. (rigid3d.h/sim3d.h's Interpolate instead
// interpolates rotation and translation separately.)
Rigid3d InterpolateGeodesic(const Rigid3d& a, const Rigid3d& b, double t);
Sim3d InterpolateGeodesic(const Sim3d& a, const Sim3d& b, double t);

}  // namespace magist3r
