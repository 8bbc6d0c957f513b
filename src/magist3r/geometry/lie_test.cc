#include "magist3r/geometry/lie.h"

#include <cmath>
#include <random>

#include <gtest/gtest.h>
#include <unsupported/Eigen/MatrixFunctions>

namespace magist3r {
namespace {

// Tangent vectors of several sizes: tiny (Taylor branch), around the branch
// switch (1e-2), moderate and near pi.
std::vector<Vector7d> TestTangents() {
  std::mt19937 rng(7);
  std::normal_distribution<double> g(0, 1);
  std::vector<Vector7d> out;
  for (double rot : {0.0, 1e-9, 3e-3, 0.0099, 0.0101, 0.3, 1.5, 3.0}) {
    for (double sig : {0.0, 1e-8, 0.2, -1.3, 2.5}) {
      Vector7d xi;
      Eigen::Vector3d axis(g(rng), g(rng), g(rng));
      axis.normalize();
      xi << g(rng), g(rng), g(rng), rot * axis, sig;
      out.push_back(xi);
      out.push_back(0.02 * xi);  // pose-graph residual sizes (series branch)
    }
  }
  return out;
}

Vector6d SE3Part(const Vector7d& xi) { return xi.head<6>(); }

Eigen::Matrix4d ToMatrix4(const Sim3d& T) { return T.ToMatrix4(); }

TEST(Lie, HatVee) {
  const Eigen::Vector3d a(0.3, -1.2, 2.0), b(-0.7, 0.4, 0.9);
  EXPECT_LT((Hat(a) * b - a.cross(b)).norm(), 1e-15);
  EXPECT_LT((Vee(Hat(a)) - a).norm(), 1e-15);
  Vector7d xi;
  xi << 1, 2, 3, 0.1, 0.2, 0.3, -0.4;
  EXPECT_LT((Sim3Vee(Sim3Hat(xi)) - xi).norm(), 1e-15);
  EXPECT_LT((SE3Vee(SE3Hat(SE3Part(xi))) - SE3Part(xi)).norm(), 1e-15);
}

TEST(Lie, ExpMatchesMatrixExponential) {
  for (const Vector7d& xi : TestTangents()) {
    const Eigen::Matrix4d ref = Eigen::Matrix4d(Sim3Hat(xi).exp());
    EXPECT_LT((ToMatrix4(Sim3Exp(xi)) - ref).norm(), 1e-12 * (1 + ref.norm())) << xi.transpose();
    const Eigen::Matrix4d ref6 = Eigen::Matrix4d(SE3Hat(SE3Part(xi)).exp());
    EXPECT_LT((SE3Exp(SE3Part(xi)).ToMatrix4() - ref6).norm(), 1e-12 * (1 + ref6.norm()));
    const Eigen::Matrix3d R = Eigen::Matrix3d(Hat(xi.segment<3>(3)).exp());
    EXPECT_LT((SO3Exp(xi.segment<3>(3)).toRotationMatrix() - R).norm(), 1e-14);
  }
}

TEST(Lie, LogExpRoundTrip) {
  for (const Vector7d& xi : TestTangents()) {
    EXPECT_LT((Sim3Log(Sim3Exp(xi)) - xi).norm(), 1e-10 * (1 + xi.norm())) << xi.transpose();
    EXPECT_LT((SE3Log(SE3Exp(SE3Part(xi))) - SE3Part(xi)).norm(), 1e-10 * (1 + xi.norm()));
    const Eigen::Vector3d phi = xi.segment<3>(3);
    EXPECT_LT((SO3Log(SO3Exp(phi)) - phi).norm(), 1e-13);
    EXPECT_LT((SO3Log(SO3Exp(phi).toRotationMatrix()) - phi).norm(), 1e-12);
  }
  // Exp(Log(T)) = T for a group element; quaternion sign does not matter.
  const Sim3d T(0.37, Eigen::Quaterniond(-0.2, 0.5, -0.7, 0.1), Eigen::Vector3d(3, -1, 2));
  EXPECT_LT((ToMatrix4(Sim3Exp(Sim3Log(T))) - ToMatrix4(T)).norm(), 1e-12);
  Eigen::Quaterniond q = T.rotation;
  q.coeffs() = -q.coeffs();
  EXPECT_LT((SO3Log(q) - SO3Log(T.rotation)).norm(), 1e-14);
  EXPECT_LE(SO3Log(q).norm(), M_PI + 1e-12);
}

TEST(Lie, GroupLaws) {
  const auto xs = TestTangents();
  for (std::size_t i = 0; i + 2 < xs.size(); i += 3) {
    const Sim3d a = Sim3Exp(xs[i]), b = Sim3Exp(xs[i + 1]), c = Sim3Exp(xs[i + 2]);
    EXPECT_LT((ToMatrix4((a * b) * c) - ToMatrix4(a * (b * c))).norm(), 1e-10);
    EXPECT_LT((ToMatrix4(a * a.Inverse()) - Eigen::Matrix4d::Identity()).norm(), 1e-12);
    // Exp(-xi) = Exp(xi)^-1
    EXPECT_LT((ToMatrix4(Sim3Exp(-xs[i])) - ToMatrix4(a.Inverse())).norm(), 1e-10);
    const Rigid3d r = SE3Exp(SE3Part(xs[i])), s = SE3Exp(SE3Part(xs[i + 1]));
    EXPECT_LT(((r * s).Inverse().ToMatrix4() - (s.Inverse() * r.Inverse()).ToMatrix4()).norm(),
              1e-12);
  }
}

TEST(Lie, AdjointIdentities) {
  const auto xs = TestTangents();
  for (std::size_t i = 0; i + 1 < xs.size(); i += 2) {
    const Sim3d T = Sim3Exp(xs[i]);
    const Vector7d d = 0.3 * xs[i + 1];
    // T Exp(d) T^-1 = Exp(Ad(T) d)
    EXPECT_LT((ToMatrix4(T * Sim3Exp(d) * T.Inverse()) - ToMatrix4(Sim3Exp(Sim3Adjoint(T) * d)))
                  .norm(),
              1e-9 * (1 + ToMatrix4(T).norm()));
    const Rigid3d R = SE3Exp(SE3Part(xs[i]));
    const Vector6d e = SE3Part(d);
    EXPECT_LT(((R * SE3Exp(e) * R.Inverse()).ToMatrix4() - SE3Exp(SE3Adjoint(R) * e).ToMatrix4())
                  .norm(),
              1e-10 * (1 + R.translation.norm()));
    // Small adjoint is the Lie bracket.
    const Vector7d a = xs[i], b = xs[i + 1];
    const Eigen::Matrix4d A = Sim3Hat(a), B = Sim3Hat(b);
    EXPECT_LT((Sim3SmallAdjoint(a) * b - Sim3Vee(A * B - B * A)).norm(), 1e-12);
    const Eigen::Matrix4d A6 = SE3Hat(SE3Part(a)), B6 = SE3Hat(SE3Part(b));
    EXPECT_LT((SE3SmallAdjoint(SE3Part(a)) * SE3Part(b) - SE3Vee(A6 * B6 - B6 * A6)).norm(),
              1e-12);
  }
}

// Numerical Jacobian of f at 0 by central differences.
template <int N, typename F>
Eigen::Matrix<double, N, N> NumericJacobian(F f) {
  Eigen::Matrix<double, N, N> J;
  const double h = 1e-6;
  for (int k = 0; k < N; ++k) {
    Eigen::Matrix<double, N, 1> d = Eigen::Matrix<double, N, 1>::Zero();
    d(k) = h;
    J.col(k) = (f(d) - f(-d)) / (2 * h);
  }
  return J;
}

TEST(Lie, SO3JacobiansMatchNumeric) {
  for (const Vector7d& x : TestTangents()) {
    const Eigen::Vector3d phi = x.segment<3>(3);
    const Eigen::Quaterniond q = SO3Exp(phi);
    // Exp(phi + d) = Exp(phi) Exp(Jr d): Jr = d Log(Exp(phi)^-1 Exp(phi + d)) / d d
    const Eigen::Matrix3d Jr = NumericJacobian<3>(
        [&](const Eigen::Vector3d& d) { return SO3Log(q.conjugate() * SO3Exp(phi + d)); });
    const Eigen::Matrix3d Jl = NumericJacobian<3>(
        [&](const Eigen::Vector3d& d) { return SO3Log(SO3Exp(phi + d) * q.conjugate()); });
    EXPECT_LT((SO3RightJacobian(phi) - Jr).norm(), 1e-7);
    EXPECT_LT((SO3LeftJacobian(phi) - Jl).norm(), 1e-7);
    EXPECT_LT((SO3LeftJacobianInverse(phi) * SO3LeftJacobian(phi) - Eigen::Matrix3d::Identity())
                  .norm(),
              1e-12);
    EXPECT_LT(
        (SO3RightJacobianInverse(phi) * SO3RightJacobian(phi) - Eigen::Matrix3d::Identity()).norm(),
        1e-12);
  }
}

TEST(Lie, SE3JacobiansMatchNumeric) {
  for (const Vector7d& x : TestTangents()) {
    const Vector6d xi = SE3Part(x);
    const Rigid3d T = SE3Exp(xi), Ti = T.Inverse();
    const Matrix6d Jr = NumericJacobian<6>(
        [&](const Vector6d& d) { return SE3Log(Ti * SE3Exp(xi + d)); });
    const Matrix6d Jl = NumericJacobian<6>(
        [&](const Vector6d& d) { return SE3Log(SE3Exp(xi + d) * Ti); });
    EXPECT_LT((SE3RightJacobian(xi) - Jr).norm(), 1e-6) << xi.transpose();
    EXPECT_LT((SE3LeftJacobian(xi) - Jl).norm(), 1e-6) << xi.transpose();
    EXPECT_LT((SE3LeftJacobianInverse(xi) * SE3LeftJacobian(xi) - Matrix6d::Identity()).norm(),
              1e-11);
    EXPECT_LT((SE3RightJacobianInverse(xi) * SE3RightJacobian(xi) - Matrix6d::Identity()).norm(),
              1e-11);
  }
}

TEST(Lie, Sim3JacobiansMatchNumeric) {
  for (const Vector7d& xi : TestTangents()) {
    const Sim3d T = Sim3Exp(xi), Ti = T.Inverse();
    const Matrix7d Jr = NumericJacobian<7>(
        [&](const Vector7d& d) { return Sim3Log(Ti * Sim3Exp(xi + d)); });
    const Matrix7d Jl = NumericJacobian<7>(
        [&](const Vector7d& d) { return Sim3Log(Sim3Exp(xi + d) * Ti); });
    const double tol = 1e-6 * (1 + std::exp(std::abs(xi(6))));
    EXPECT_LT((Sim3RightJacobian(xi) - Jr).norm(), tol) << xi.transpose();
    EXPECT_LT((Sim3LeftJacobian(xi) - Jl).norm(), tol) << xi.transpose();
    EXPECT_LT((Sim3RightJacobianInverse(xi) * Sim3RightJacobian(xi) - Matrix7d::Identity()).norm(),
              1e-10);
    // With sigma = 0 the SE(3) block agrees with the closed form.
    Vector7d se = xi;
    se(6) = 0;
    EXPECT_LT((Sim3LeftJacobian(se).topLeftCorner<6, 6>() - SE3LeftJacobian(SE3Part(se))).norm(),
              1e-11);
    // Jl = Ad(Exp(xi)) Jr
    EXPECT_LT((Sim3LeftJacobian(xi) - Sim3Adjoint(T) * Sim3RightJacobian(xi)).norm(), 1e-9 * (1 + Sim3Adjoint(T).norm()));
  }
}

TEST(Lie, Sim3RelativeErrorJacobians) {
  const auto xs = TestTangents();
  for (std::size_t i = 0; i + 2 < xs.size(); i += 3) {
    const Sim3d a = Sim3Exp(xs[i]), b = Sim3Exp(xs[i + 1]);
    // A measurement near (but not at) a^-1 b so the residual is non-zero.
    Vector7d noise;
    noise << 0.05, -0.02, 0.03, 0.01, 0.04, -0.03, 0.02;
    const Sim3d meas = a.Inverse() * b * Sim3Exp(noise);
    const Sim3RelativeResidual r = Sim3RelativeError(a, b, meas);
    EXPECT_LT((r.residual + noise).norm(), 1e-10);
    const Matrix7d Da = NumericJacobian<7>(
        [&](const Vector7d& d) { return Sim3RelativeError(a * Sim3Exp(d), b, meas).residual; });
    const Matrix7d Db = NumericJacobian<7>(
        [&](const Vector7d& d) { return Sim3RelativeError(a, b * Sim3Exp(d), meas).residual; });
    EXPECT_LT((r.d_a - Da).norm(), 1e-6 * (1 + Da.norm()));
    EXPECT_LT((r.d_b - Db).norm(), 1e-6 * (1 + Db.norm()));
  }
}

TEST(Lie, Sim3JacobianSeriesAndExpmAgree) {
  // Just below and above the switch between the two computations.
  Vector7d dir;
  dir << 0.3, -0.2, 0.1, 0.2, 0.1, -0.3, 0.15;
  dir /= Sim3SmallAdjoint(dir).cwiseAbs().rowwise().sum().maxCoeff();
  const Matrix7d below = Sim3LeftJacobian(0.4999999 * dir);
  const Matrix7d above = Sim3LeftJacobian(0.5000001 * dir);
  EXPECT_LT((below - above).norm(), 1e-6);
  // Jl Jl^-1 = I on both sides, and Jl(xi) - Jl(-xi) = ad(xi) + O(xi^3).
  for (double s : {0.4999999, 0.5000001}) {
    const Vector7d xi = s * dir;
    EXPECT_LT((Sim3LeftJacobian(xi) * Sim3LeftJacobianInverse(xi) - Matrix7d::Identity()).norm(), 1e-12);
  }
}

TEST(Lie, InterpolationEndpoints) {
  const Sim3d a(0.5, SO3Exp(Eigen::Vector3d(0.1, 0.2, -0.3)), Eigen::Vector3d(1, 2, 3));
  const Sim3d b(2.0, SO3Exp(Eigen::Vector3d(-1.0, 0.4, 0.8)), Eigen::Vector3d(-2, 0, 5));
  EXPECT_LT((ToMatrix4(InterpolateGeodesic(a, b, 0.0)) - ToMatrix4(a)).norm(), 1e-12);
  EXPECT_LT((ToMatrix4(InterpolateGeodesic(a, b, 1.0)) - ToMatrix4(b)).norm(), 1e-10);
  EXPECT_NEAR(InterpolateGeodesic(a, b, 0.5).scale, 1.0, 1e-12);  // geometric mean
  EXPECT_LT((ToMatrix4(Interpolate(a, b, 0.0)) - ToMatrix4(a)).norm(), 1e-12);
  EXPECT_LT((ToMatrix4(Interpolate(a, b, 1.0)) - ToMatrix4(b)).norm(), 1e-12);
  const Rigid3d r = a.ToRigid(), s = b.ToRigid();
  EXPECT_LT((InterpolateGeodesic(r, s, 0.0).ToMatrix4() - r.ToMatrix4()).norm(), 1e-12);
  EXPECT_LT((InterpolateGeodesic(r, s, 1.0).ToMatrix4() - s.ToMatrix4()).norm(), 1e-10);
  EXPECT_LT((Interpolate(r, s, 1.0).ToMatrix4() - s.ToMatrix4()).norm(), 1e-12);
  // Midpoint rotation is halfway in angle.
  const Rigid3d mid = InterpolateGeodesic(r, s, 0.5);
  EXPECT_NEAR(RotationAngle(r.rotation, mid.rotation), 0.5 * RotationAngle(r.rotation, s.rotation),
              1e-12);
}

}  // namespace
}  // namespace magist3r
