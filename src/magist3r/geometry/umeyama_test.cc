#include "magist3r/geometry/umeyama.h"

#include <cmath>
#include <random>

#include <gtest/gtest.h>

#include "magist3r/geometry/lie.h"
#include "magist3r/geometry/ransac.h"
#include "magist3r/util/check.h"

namespace magist3r {
namespace {

const Sim3d kTruth(2.5, SO3Exp(Eigen::Vector3d(0.4, -1.1, 0.7)), Eigen::Vector3d(1.0, -3.0, 0.5));

struct Data {
  std::vector<Eigen::Vector3d> src, dst;
  std::vector<bool> outlier;
};

// Points in a 4 m box mapped by T, with Gaussian noise and a fraction of
// outliers replaced by random points.
Data MakeData(const Sim3d& T, int n, double noise, double outlier_fraction, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-2, 2);
  std::normal_distribution<double> g(0, noise > 0 ? noise : 1);
  std::uniform_real_distribution<double> coin(0, 1);
  Data d;
  for (int i = 0; i < n; ++i) {
    const Eigen::Vector3d p(u(rng), u(rng), u(rng));
    Eigen::Vector3d q = T * p;
    if (noise > 0) q += Eigen::Vector3d(g(rng), g(rng), g(rng));
    const bool out = coin(rng) < outlier_fraction;
    if (out) q = T * Eigen::Vector3d(u(rng), u(rng), u(rng)) + Eigen::Vector3d(3, 3, 3);
    d.src.push_back(p);
    d.dst.push_back(q);
    d.outlier.push_back(out);
  }
  return d;
}

double RotationErrorDeg(const Eigen::Quaterniond& a, const Eigen::Quaterniond& b) {
  return RotationAngle(a, b) * 180.0 / M_PI;
}

TEST(Umeyama, ExactSim3AndRigid3) {
  const Data d = MakeData(kTruth, 20, 0, 0, 1);
  const Sim3Alignment a = EstimateSim3(d.src, d.dst);
  ASSERT_TRUE(a.success) << a.failure;
  EXPECT_NEAR(a.dst_from_src.scale, 2.5, 1e-12);
  EXPECT_LT(RotationErrorDeg(a.dst_from_src.rotation, kTruth.rotation), 1e-9);
  EXPECT_LT((a.dst_from_src.translation - kTruth.translation).norm(), 1e-11);
  EXPECT_LT(a.rms_residual, 1e-11);
  EXPECT_EQ(a.num_points, 20);

  const Sim3d rigid_truth(1.0, kTruth.rotation, kTruth.translation);
  const Data r = MakeData(rigid_truth, 10, 0, 0, 2);
  const Rigid3Alignment b = EstimateRigid3(r.src, r.dst);
  ASSERT_TRUE(b.success);
  EXPECT_LT((b.dst_from_src.ToMatrix() - rigid_truth.ToRigid().ToMatrix()).norm(), 1e-11);
  // Rigid fit of scaled data keeps scale 1 and has a residual.
  const Rigid3Alignment c = EstimateRigid3(d.src, d.dst);
  ASSERT_TRUE(c.success);
  EXPECT_GT(c.rms_residual, 0.5);
}

TEST(Umeyama, MinimalThreePointsAndReflectionCase) {
  // Three points are enough; coplanar data must give a rotation, not a reflection.
  const std::vector<Eigen::Vector3d> src = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}};
  std::vector<Eigen::Vector3d> dst;
  for (const auto& p : src) dst.push_back(kTruth * p);
  const Sim3Alignment a = EstimateSim3(src, dst);
  ASSERT_TRUE(a.success) << a.failure;
  EXPECT_NEAR(a.dst_from_src.RotationMatrix().determinant(), 1.0, 1e-12);
  EXPECT_LT((a.dst_from_src.ToMatrix() - kTruth.ToMatrix()).norm(), 1e-10);
}

TEST(Umeyama, WeightsSelectPoints) {
  Data d = MakeData(kTruth, 30, 0, 0, 3);
  std::vector<double> w(30, 1.0);
  for (int i = 0; i < 10; ++i) {
    d.dst[i] += Eigen::Vector3d(5, 0, 0);  // corrupted, zero weight
    w[i] = 0.0;
  }
  const Sim3Alignment a = EstimateSim3(d.src, d.dst, w);
  ASSERT_TRUE(a.success);
  EXPECT_EQ(a.num_points, 20);
  EXPECT_LT((a.dst_from_src.ToMatrix() - kTruth.ToMatrix()).norm(), 1e-10);
  // Weighted = duplicated points.
  Data e = MakeData(kTruth, 8, 0.05, 0, 4);
  std::vector<double> w2(8, 1.0);
  w2[0] = 3.0;
  std::vector<Eigen::Vector3d> src = e.src, dst = e.dst;
  src.push_back(e.src[0]);
  dst.push_back(e.dst[0]);
  src.push_back(e.src[0]);
  dst.push_back(e.dst[0]);
  const Sim3Alignment x = EstimateSim3(e.src, e.dst, w2), y = EstimateSim3(src, dst);
  EXPECT_LT((x.dst_from_src.ToMatrix() - y.dst_from_src.ToMatrix()).norm(), 1e-12);
  EXPECT_NEAR(x.rms_residual, y.rms_residual, 1e-12);
}

TEST(Umeyama, NoisyRecoversTransformAndKnownRms) {
  const Data d = MakeData(kTruth, 2000, 0.01, 0, 5);
  const Sim3Alignment a = EstimateSim3(d.src, d.dst);
  ASSERT_TRUE(a.success);
  EXPECT_NEAR(a.dst_from_src.scale, 2.5, 2e-3);
  EXPECT_LT(RotationErrorDeg(a.dst_from_src.rotation, kTruth.rotation), 0.05);
  EXPECT_LT((a.dst_from_src.translation - kTruth.translation).norm(), 3e-3);
  // rms of 3D Gaussian noise with sigma 1 cm is sqrt(3) cm (minus 7 dof).
  EXPECT_NEAR(a.rms_residual, 0.01 * std::sqrt(3.0), 1e-3);
  // The least-squares estimate beats the truth on its own data.
  double truth_sq = 0;
  for (double r : AlignmentResiduals(kTruth, d.src, d.dst)) truth_sq += r * r;
  EXPECT_LE(a.rms_residual, std::sqrt(truth_sq / d.src.size()));
}

TEST(Umeyama, DegenerateInputFailsWithReason) {
  std::vector<Eigen::Vector3d> two = {{0, 0, 0}, {1, 0, 0}};
  EXPECT_FALSE(EstimateSim3(two, two).success);
  EXPECT_NE(EstimateSim3(two, two).failure.find("at least 3"), std::string::npos);
  std::vector<Eigen::Vector3d> line = {{0, 0, 0}, {1, 0, 0}, {2, 0, 0}, {3, 0, 0}};
  const auto a = EstimateRigid3(line, line);
  EXPECT_FALSE(a.success);
  EXPECT_NE(a.failure.find("collinear"), std::string::npos);
  std::vector<Eigen::Vector3d> same(5, Eigen::Vector3d(1, 2, 3));
  std::vector<Eigen::Vector3d> spread = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, 1}, {1, 1, 1}};
  EXPECT_NE(EstimateSim3(same, spread).failure.find("source points coincide"), std::string::npos);
  EXPECT_NE(EstimateSim3(spread, same).failure.find("destination"), std::string::npos);
  std::vector<Eigen::Vector3d> bad = spread;
  bad[2].x() = NAN;
  EXPECT_FALSE(EstimateSim3(bad, spread).success);
  EXPECT_FALSE(EstimateSim3(spread, spread, {1, 1, -1, 1, 1}).success);
  EXPECT_FALSE(EstimateSim3(spread, spread, {1, 1, 0, 0, 0}).success);
}

TEST(Umeyama, RobustHuberDownweightsOutliers) {
  const Sim3d rigid_truth(1.0, kTruth.rotation, kTruth.translation);
  for (const bool with_scale : {true, false}) {
    const Sim3d truth = with_scale ? kTruth : rigid_truth;
    const Data d = MakeData(truth, 400, 0.005, 0.15, 6);
    RobustAlignmentOptions opt;
    opt.huber_threshold = 0.02;
    Sim3d est;
    std::vector<double> weights;
    int inliers = 0;
    if (with_scale) {
      const auto plain = EstimateSim3(d.src, d.dst);
      const auto r = EstimateSim3Robust(d.src, d.dst, opt);
      ASSERT_TRUE(r.success) << r.failure;
      est = r.dst_from_src;
      weights = r.robust_weights;
      inliers = r.num_inliers;
      EXPECT_GT(r.iterations, 1);
      // The plain fit is pulled off by the outliers; the robust one is not.
      EXPECT_GT((plain.dst_from_src.translation - truth.translation).norm(), 0.1);
    } else {
      const auto r = EstimateRigid3Robust(d.src, d.dst, opt);
      ASSERT_TRUE(r.success) << r.failure;
      est = Sim3d(r.dst_from_src);
      weights = r.robust_weights;
      inliers = r.num_inliers;
    }
    EXPECT_NEAR(est.scale, truth.scale, 5e-3);
    EXPECT_LT(RotationErrorDeg(est.rotation, truth.rotation), 0.3);
    EXPECT_LT((est.translation - truth.translation).norm(), 0.02);
    int true_inliers = 0;
    for (std::size_t i = 0; i < d.outlier.size(); ++i) {
      if (d.outlier[i]) {
        EXPECT_LT(weights[i], 0.1);
      } else {
        ++true_inliers;
      }
    }
    EXPECT_GE(inliers, true_inliers * 0.95);
    EXPECT_LE(inliers, true_inliers + 2);
  }
}

TEST(Umeyama, RobustOptionsCheck) {
  RobustAlignmentOptions opt;
  opt.huber_threshold = 0;
  try {
    opt.Check();
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("huber_threshold"), std::string::npos);
  }
  opt = {};
  opt.max_iterations = -1;
  EXPECT_THROW(opt.Check(), Error);
}

TEST(Ransac, RecoversSim3WithManyOutliers) {
  // 60% outliers: far beyond what the Huber fit from a least-squares start takes.
  const Data d = MakeData(kTruth, 500, 0.005, 0.6, 8);
  RansacOptions opt;
  opt.max_error = 0.03;
  opt.seed = 42;
  const RansacResult<Sim3d> r = EstimateSim3Ransac(d.src, d.dst, opt);
  ASSERT_TRUE(r.success);
  EXPECT_NEAR(r.model.scale, 2.5, 5e-3);
  EXPECT_LT(RotationErrorDeg(r.model.rotation, kTruth.rotation), 0.3);
  EXPECT_LT((r.model.translation - kTruth.translation).norm(), 0.02);
  int wrong = 0, true_inliers = 0;
  for (std::size_t i = 0; i < d.outlier.size(); ++i) {
    if (!d.outlier[i]) ++true_inliers;
    if (d.outlier[i] && r.inlier_mask[i]) ++wrong;
  }
  EXPECT_LE(wrong, 2);
  EXPECT_GE(r.num_inliers, true_inliers * 0.95);
  // Adaptive stopping: far fewer than max_iterations for 40% inliers (needs ~105).
  EXPECT_LT(r.num_iterations, opt.max_iterations);
  EXPECT_GE(r.num_iterations, opt.min_iterations);
  // Same seed, same result.
  const RansacResult<Sim3d> again = EstimateSim3Ransac(d.src, d.dst, opt);
  EXPECT_EQ(again.num_iterations, r.num_iterations);
  EXPECT_EQ(again.inlier_mask, r.inlier_mask);
}

TEST(Ransac, Rigid3AndTooLittleData) {
  const Sim3d rigid_truth(1.0, kTruth.rotation, kTruth.translation);
  const Data d = MakeData(rigid_truth, 200, 0.002, 0.3, 9);
  RansacOptions opt;
  opt.max_error = 0.01;
  const RansacResult<Rigid3d> r = EstimateRigid3Ransac(d.src, d.dst, opt);
  ASSERT_TRUE(r.success);
  EXPECT_LT((r.model.translation - rigid_truth.translation).norm(), 5e-3);
  EXPECT_NEAR(r.InlierRatio(), 0.7, 0.08);
  std::vector<Eigen::Vector3d> two(2, Eigen::Vector3d::Zero());
  EXPECT_FALSE(EstimateRigid3Ransac(two, two, opt).success);
  // All-degenerate data (collinear) gives no model.
  std::vector<Eigen::Vector3d> line;
  for (int i = 0; i < 10; ++i) line.emplace_back(i, 0, 0);
  EXPECT_FALSE(EstimateSim3Ransac(line, line, opt).success);
}

TEST(Ransac, RequiredIterationsAndOptions) {
  EXPECT_EQ(RansacRequiredIterations(1.0, 3, 0.99, 1000), 1);
  EXPECT_EQ(RansacRequiredIterations(0.0, 3, 0.99, 1000), 1000);
  // log(0.01) / log(1 - 0.5^3) = 34.5 -> 35
  EXPECT_EQ(RansacRequiredIterations(0.5, 3, 0.99, 1000), 35);
  EXPECT_EQ(RansacRequiredIterations(0.01, 3, 0.99, 1000), 1000);
  RansacOptions opt;
  opt.confidence = 1.0;
  EXPECT_THROW(opt.Check(), Error);
  opt = {};
  opt.min_iterations = 50;
  opt.max_iterations = 10;
  try {
    opt.Check();
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("max_iterations"), std::string::npos);
  }
}

// A 1D line estimator exercising the template with its own types and
// without EstimateNonMinimal.
struct LineEstimator {
  using Sample = Eigen::Vector2d;
  using Model = Eigen::Vector2d;  // y = a x + b
  static constexpr int kMinNumSamples = 2;
  std::vector<Model> Estimate(const std::vector<Sample>& s) const {
    if (s.size() == 2) {
      if (std::abs(s[1].x() - s[0].x()) < 1e-12) return {};
      const double a = (s[1].y() - s[0].y()) / (s[1].x() - s[0].x());
      return {Model(a, s[0].y() - a * s[0].x())};
    }
    Eigen::MatrixXd A(s.size(), 2);
    Eigen::VectorXd y(s.size());
    for (std::size_t i = 0; i < s.size(); ++i) {
      A(i, 0) = s[i].x();
      A(i, 1) = 1;
      y(i) = s[i].y();
    }
    return {Model(A.colPivHouseholderQr().solve(y))};
  }
  void Residuals(const Model& m, const std::vector<Sample>& data, std::vector<double>* r) const {
    r->resize(data.size());
    for (std::size_t i = 0; i < data.size(); ++i)
      (*r)[i] = std::abs(data[i].y() - m(0) * data[i].x() - m(1));
  }
};

TEST(Ransac, GenericEstimatorLine) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-10, 10);
  std::vector<Eigen::Vector2d> pts;
  for (int i = 0; i < 100; ++i) {
    const double x = u(rng);
    pts.emplace_back(x, i % 2 ? 0.5 * x - 1 : u(rng));
  }
  RansacOptions opt;
  opt.max_error = 1e-6;
  const auto r = RANSAC<LineEstimator>(opt).Estimate(pts);
  ASSERT_TRUE(r.success);
  EXPECT_NEAR(r.model(0), 0.5, 1e-9);
  EXPECT_NEAR(r.model(1), -1.0, 1e-9);
  EXPECT_EQ(r.num_inliers, 50);
}

}  // namespace
}  // namespace magist3r
