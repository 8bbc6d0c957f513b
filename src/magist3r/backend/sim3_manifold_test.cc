// The node manifold and the edge cost against numerical differentiation.
#include "magist3r/backend/sim3_manifold.h"

#include <ceres/gradient_checker.h>
#include <ceres/manifold_test_utils.h>
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <memory>
#include <random>
#include <vector>

#include "magist3r/backend/sim3_edge_cost.h"
#include "magist3r/geometry/lie.h"

namespace magist3r {
namespace {

using Params = Eigen::Matrix<double, kSim3ParameterSize, 1>;

Params ToParams(const Sim3d& t) {
  Params p;
  Sim3ToParameters(t, p.data());
  return p;
}

// Random poses: rotations up to ~pi, scales from ~0.1 to ~10.
std::vector<Sim3d> RandomPoses(int n, unsigned seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> g(0, 1);
  std::vector<Sim3d> out;
  for (int i = 0; i < n; ++i) {
    Vector7d xi;
    xi << 3 * g(rng), 3 * g(rng), 3 * g(rng), 1.2 * g(rng), 1.2 * g(rng), 1.2 * g(rng),
        0.8 * g(rng);
    out.push_back(Sim3Exp(xi));
  }
  return out;
}

Vector7d RandomTangent(std::mt19937& rng, double size) {
  std::normal_distribution<double> g(0, size);
  Vector7d d;
  for (int i = 0; i < 7; ++i) d(i) = g(rng);
  return d;
}

TEST(Sim3Manifold, ParametersRoundTrip) {
  for (const Sim3d& t : RandomPoses(10, 1)) {
    const Sim3d u = Sim3FromParameters(ToParams(t).data());
    EXPECT_NEAR(u.scale, t.scale, 1e-12 * t.scale);
    EXPECT_LT((u.translation - t.translation).norm(), 1e-12);
    EXPECT_LT(u.rotation.angularDistance(t.rotation), 1e-12);
  }
}

TEST(Sim3Manifold, CeresManifoldInvariants) {
  using namespace ceres;  // the matchers and macro of manifold_test_utils.h
  std::mt19937 rng(3);
  for (const bool fixed_scale : {false, true}) {
    const Sim3Manifold manifold(fixed_scale);
    for (const Sim3d& t : RandomPoses(8, 2)) {
      const Vector x = ToParams(t);
      const Vector7d d7 = RandomTangent(rng, 0.4);
      const Vector delta = d7.head(manifold.TangentSize());
      Vector y(kSim3ParameterSize);
      const Vector7d d2 = RandomTangent(rng, 0.6);
      manifold.Plus(x.data(), d2.data(), y.data());
      EXPECT_THAT_MANIFOLD_INVARIANTS_HOLD(manifold, x, delta, y, 1e-9);
    }
  }
}

TEST(Sim3Manifold, PlusIsRightPerturbationAndMinusInvertsIt) {
  std::mt19937 rng(4);
  const Sim3Manifold sim3(false), se3(true);
  for (const Sim3d& t : RandomPoses(10, 5)) {
    const Params x = ToParams(t);
    const Vector7d d = RandomTangent(rng, 0.5);
    Params y;
    ASSERT_TRUE(sim3.Plus(x.data(), d.data(), y.data()));
    const Sim3d expected = t * Sim3Exp(d);
    const Sim3d got = Sim3FromParameters(y.data());
    EXPECT_NEAR(got.scale, expected.scale, 1e-12 * expected.scale);
    EXPECT_LT((got.translation - expected.translation).norm(), 1e-10);
    EXPECT_LT(got.rotation.angularDistance(expected.rotation), 1e-12);
    Vector7d back;
    ASSERT_TRUE(sim3.Minus(y.data(), x.data(), back.data()));
    EXPECT_LT((back - d).norm(), 1e-10);

    // SE(3): the scale parameter does not move at all.
    Params z;
    ASSERT_TRUE(se3.Plus(x.data(), d.data(), z.data()));
    EXPECT_EQ(z(7), x(7));
    Vector6d back6;
    ASSERT_TRUE(se3.Minus(z.data(), x.data(), back6.data()));
    EXPECT_LT((back6 - d.head<6>()).norm(), 1e-10);
  }
}

TEST(Sim3Manifold, TangentFromParametersInvertsPlusJacobian) {
  for (const bool fixed_scale : {false, true}) {
    const Sim3Manifold manifold(fixed_scale);
    const int n = manifold.TangentSize();
    for (const Sim3d& t : RandomPoses(6, 6)) {
      const Params x = ToParams(t);
      Eigen::Matrix<double, kSim3ParameterSize, Eigen::Dynamic, Eigen::RowMajor> P(
          kSim3ParameterSize, n);
      ASSERT_TRUE(manifold.PlusJacobian(x.data(), P.data()));
      const Eigen::MatrixXd MP = Sim3TangentFromParameters(x.data()) * P;
      EXPECT_LT((MP - Eigen::MatrixXd::Identity(7, n)).norm(), 1e-12);
    }
  }
}

TEST(Sim3EdgeCost, SqrtInformation) {
  std::mt19937 rng(8);
  std::normal_distribution<double> g(0, 1);
  Eigen::Matrix<double, 7, 5> A;
  for (int i = 0; i < 7; ++i)
    for (int j = 0; j < 5; ++j) A(i, j) = g(rng);
  for (const Matrix7d& info : {Matrix7d(A * A.transpose()),  // rank 5
                               Matrix7d(A * A.transpose() + Matrix7d::Identity()),
                               Matrix7d(Vector7d(1, 2, 3, 4e4, 5e4, 6e4, 1e6).asDiagonal())}) {
    const Matrix7d L = SqrtInformation(info);
    EXPECT_LT((L.transpose() * L - info).norm(), 1e-9 * info.norm());
  }
}

// An information matrix with correlations (as an aligner's is).
Matrix7d TestInformation() {
  Eigen::Matrix<double, 7, 7> A;
  A << 3, 0.2, 0, 0.1, 0, 0, 0.3,  //
      0, 2, 0.1, 0, 0.2, 0, 0,     //
      0, 0, 4, 0, 0, 0.3, 0.1,     //
      0, 0, 0, 9, 0.5, 0, 0,       //
      0, 0, 0, 0, 8, 0.4, 0,       //
      0, 0, 0, 0, 0, 7, 0.2,       //
      0, 0, 0, 0, 0, 0, 5;
  return A.transpose() * A;
}

// Central differences of f over right perturbations of one pose.
template <typename F>
Matrix7d NumericTangentJacobian(F f) {
  Matrix7d J;
  const double h = 1e-6;
  for (int k = 0; k < 7; ++k) {
    Vector7d d = Vector7d::Zero();
    d(k) = h;
    J.col(k) = (f(d) - f(-d)) / (2 * h);
  }
  return J;
}

TEST(Sim3EdgeCost, ResidualIsWhitenedLogOfTheMismatch) {
  std::mt19937 rng(9);
  const std::vector<Sim3d> poses = RandomPoses(8, 10);
  const Matrix7d info = TestInformation();
  const Matrix7d L = SqrtInformation(info);
  for (std::size_t i = 0; i + 1 < poses.size(); i += 2) {
    const Sim3d& a = poses[i];
    const Sim3d& b = poses[i + 1];
    const Vector7d noise = RandomTangent(rng, 0.2);
    // meas = a^-1 b Exp(noise)  =>  Log(meas^-1 a^-1 b) = -noise exactly.
    const Sim3d meas = a.Inverse() * b * Sim3Exp(noise);
    const Sim3EdgeCost cost(meas, L);
    const Params pa = ToParams(a), pb = ToParams(b);
    const double* blocks[2] = {pa.data(), pb.data()};
    Vector7d r;
    ASSERT_TRUE(cost.Evaluate(blocks, r.data(), nullptr));
    EXPECT_LT((r - L * (-noise)).norm(), 1e-9 * (1 + r.norm()));
    EXPECT_NEAR(r.squaredNorm(), noise.dot(info * noise), 1e-8 * (1 + r.squaredNorm()));
    // The same as geometry/lie.h's relative error.
    EXPECT_LT((r - L * Sim3RelativeError(a, b, meas).residual).norm(), 1e-9 * (1 + r.norm()));
  }
}

TEST(Sim3EdgeCost, TangentJacobiansMatchNumericalDifferentiation) {
  std::mt19937 rng(11);
  const std::vector<Sim3d> poses = RandomPoses(12, 12);
  const Matrix7d L = SqrtInformation(TestInformation());
  // Small, moderate and large mismatches (rotation errors up to ~2 rad).
  for (const double mismatch : {0.0, 0.05, 0.5, 1.0}) {
    for (std::size_t i = 0; i + 1 < poses.size(); i += 2) {
      const Sim3d& a = poses[i];
      const Sim3d& b = poses[i + 1];
      const Sim3d meas = a.Inverse() * b * Sim3Exp(RandomTangent(rng, mismatch));
      const Sim3EdgeCost cost(meas, L);
      const Sim3EdgeCost::TangentEvaluation ev = cost.EvaluateTangent(a, b);
      const Matrix7d Da = NumericTangentJacobian(
          [&](const Vector7d& d) { return cost.EvaluateTangent(a * Sim3Exp(d), b).residual; });
      const Matrix7d Db = NumericTangentJacobian(
          [&](const Vector7d& d) { return cost.EvaluateTangent(a, b * Sim3Exp(d)).residual; });
      EXPECT_LT((ev.d_target - Da).norm(), 1e-6 * (1 + Da.norm())) << "mismatch " << mismatch;
      EXPECT_LT((ev.d_source - Db).norm(), 1e-6 * (1 + Db.norm())) << "mismatch " << mismatch;
    }
  }
}

// The Jacobians Ceres sees (parameter Jacobian times PlusJacobian) against
// central differences through the manifold's Plus, for both manifolds.
TEST(Sim3EdgeCost, CeresJacobiansMatchNumericalDifferentiationThroughPlus) {
  std::mt19937 rng(13);
  const std::vector<Sim3d> poses = RandomPoses(10, 14);
  const Matrix7d L = SqrtInformation(TestInformation());
  for (const bool fixed_scale : {false, true}) {
    const Sim3Manifold manifold(fixed_scale);
    const int n = manifold.TangentSize();
    for (std::size_t i = 0; i + 1 < poses.size(); i += 2) {
      const Sim3d meas = poses[i].Inverse() * poses[i + 1] * Sim3Exp(RandomTangent(rng, 0.3));
      const Sim3EdgeCost cost(meas, L);
      Params p[2] = {ToParams(poses[i]), ToParams(poses[i + 1])};
      const double* blocks[2] = {p[0].data(), p[1].data()};
      Eigen::Matrix<double, 7, kSim3ParameterSize, Eigen::RowMajor> J[2];
      double* jac[2] = {J[0].data(), J[1].data()};
      Vector7d r;
      ASSERT_TRUE(cost.Evaluate(blocks, r.data(), jac));
      for (int b = 0; b < 2; ++b) {
        Eigen::Matrix<double, kSim3ParameterSize, Eigen::Dynamic, Eigen::RowMajor> P(
            kSim3ParameterSize, n);
        manifold.PlusJacobian(p[b].data(), P.data());
        const Eigen::MatrixXd analytic = J[b] * P;
        Eigen::MatrixXd numeric(7, n);
        const double h = 1e-6;
        for (int k = 0; k < n; ++k) {
          Vector7d d = Vector7d::Zero();
          Vector7d rp, rm;
          Params moved[2] = {p[0], p[1]};
          const double* mb[2] = {moved[0].data(), moved[1].data()};
          d(k) = h;
          manifold.Plus(p[b].data(), d.data(), moved[b].data());
          cost.Evaluate(mb, rp.data(), nullptr);
          d(k) = -h;
          manifold.Plus(p[b].data(), d.data(), moved[b].data());
          cost.Evaluate(mb, rm.data(), nullptr);
          numeric.col(k) = (rp - rm) / (2 * h);
        }
        EXPECT_LT((analytic - numeric).norm(), 1e-6 * (1 + numeric.norm()))
            << "block " << b << " fixed_scale " << fixed_scale << "\n"
            << analytic << "\n\n"
            << numeric;
      }
    }
  }
}

// Ceres' own checker agrees (it differentiates numerically through Plus).
TEST(Sim3EdgeCost, CeresGradientCheckerPasses) {
  std::mt19937 rng(15);
  const std::vector<Sim3d> poses = RandomPoses(6, 16);
  const Matrix7d L = SqrtInformation(TestInformation());
  Sim3Manifold manifold(false);
  const std::vector<const ceres::Manifold*> manifolds = {&manifold, &manifold};
  ceres::NumericDiffOptions numeric_options;
  numeric_options.relative_step_size = 1e-6;
  for (std::size_t i = 0; i + 1 < poses.size(); i += 2) {
    const Sim3d meas = poses[i].Inverse() * poses[i + 1] * Sim3Exp(RandomTangent(rng, 0.3));
    const Sim3EdgeCost cost(meas, L);
    const ceres::GradientChecker checker(&cost, &manifolds, numeric_options);
    const Params pa = ToParams(poses[i]), pb = ToParams(poses[i + 1]);
    const double* blocks[2] = {pa.data(), pb.data()};
    ceres::GradientChecker::ProbeResults results;
    EXPECT_TRUE(checker.Probe(blocks, 1e-6, &results)) << results.error_log;
  }
}

TEST(Sim3EdgeCost, NonFiniteParametersFailTheEvaluation) {
  const Sim3EdgeCost cost(Sim3d(), Matrix7d::Identity());
  Params a = ToParams(Sim3d()), b = ToParams(Sim3d());
  b(0) = std::numeric_limits<double>::quiet_NaN();
  const double* blocks[2] = {a.data(), b.data()};
  Vector7d r;
  EXPECT_FALSE(cost.Evaluate(blocks, r.data(), nullptr));
}

}  // namespace
}  // namespace magist3r
