#include "magist3r/eval/reconstruction_eval.h"

#include <cmath>
#include <limits>
#include <random>

#include <gtest/gtest.h>

#include "magist3r/eval/gt_cloud.h"
#include "magist3r/geometry/lie.h"
#include "magist3r/util/check.h"

namespace magist3r {
namespace {

// A 10 cm grid on the surface of a 1 x 0.8 x 0.6 m box.
std::vector<Eigen::Vector3f> BoxGrid() {
  std::vector<Eigen::Vector3f> pts;
  for (int i = 0; i <= 10; ++i)
    for (int j = 0; j <= 8; ++j)
      for (int k = 0; k <= 6; ++k)
        if (i == 0 || i == 10 || j == 0 || j == 8 || k == 0 || k == 6)
          pts.emplace_back(0.1f * i, 0.1f * j, 0.1f * k);
  return pts;
}

std::vector<Eigen::Vector3f> RandomCloud(int n, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(-1, 1);
  std::vector<Eigen::Vector3f> p(n);
  for (auto& x : p) x = Eigen::Vector3f(u(rng), u(rng), 0.3f * u(rng));
  return p;
}

std::vector<double> BruteForce(const std::vector<Eigen::Vector3f>& queries,
                               const std::vector<Eigen::Vector3f>& points) {
  std::vector<double> d(queries.size(), std::numeric_limits<double>::infinity());
  for (std::size_t i = 0; i < queries.size(); ++i)
    for (const auto& p : points)
      d[i] = std::min(d[i], (queries[i].cast<double>() - p.cast<double>()).norm());
  return d;
}

TEST(ReconstructionEval, CloudShiftedByOneCentimetre) {
  const auto gt = BoxGrid();
  std::vector<Eigen::Vector3f> est = gt;
  for (auto& p : est) p += Eigen::Vector3f(0.01f, 0, 0);
  const ReconstructionMetrics m = EvaluateReconstruction(est, gt);
  EXPECT_NEAR(m.accuracy, 0.01, 1e-7);
  EXPECT_NEAR(m.completeness, 0.01, 1e-7);
  EXPECT_NEAR(m.accuracy_median, 0.01, 1e-7);
  EXPECT_DOUBLE_EQ(m.completion_ratio, 1.0);
  EXPECT_DOUBLE_EQ(m.precision, 1.0);
  EXPECT_DOUBLE_EQ(m.recall, 1.0);
  EXPECT_DOUBLE_EQ(m.fscore, 1.0);
  EXPECT_EQ(m.num_est_points, gt.size());
  // With a 5 mm threshold nothing is within reach.
  ReconstructionOptions opt;
  opt.fscore_threshold = 0.005;
  opt.completion_threshold = 0.005;
  const ReconstructionMetrics tight = EvaluateReconstruction(est, gt, opt);
  EXPECT_DOUBLE_EQ(tight.precision, 0.0);
  EXPECT_DOUBLE_EQ(tight.fscore, 0.0);
  EXPECT_DOUBLE_EQ(tight.completion_ratio, 0.0);
}

TEST(ReconstructionEval, HalfTheSceneMissing) {
  // Estimate = the half of the GT with x < 0.45: accuracy 0, completeness
  // = mean distance of the other half to it, recall ~ the fraction kept.
  const auto gt = BoxGrid();
  std::vector<Eigen::Vector3f> est;
  for (const auto& p : gt)
    if (p.x() < 0.45f) est.push_back(p);
  const ReconstructionMetrics m = EvaluateReconstruction(est, gt);
  EXPECT_NEAR(m.accuracy, 0.0, 1e-12);
  EXPECT_DOUBLE_EQ(m.precision, 1.0);
  const std::vector<double> d = BruteForce(gt, est);
  double mean = 0;
  int within = 0;
  for (double x : d) mean += x, within += x < 0.02;
  // Grid points tie in float; the tree may pick another of the tied points.
  EXPECT_NEAR(m.completeness, mean / d.size(), 1e-9);
  EXPECT_NEAR(m.recall, double(within) / d.size(), 1e-12);
  EXPECT_NEAR(m.fscore, 2 * m.recall / (1 + m.recall), 1e-12);
}

TEST(ReconstructionEval, KdTreeAgreesWithBruteForce) {
  const auto points = RandomCloud(3000, 1);
  const auto queries = RandomCloud(500, 2);
  const PointKdTree tree(points);
  EXPECT_EQ(tree.size(), points.size());
  const std::vector<double> kd = tree.NearestDistances(queries, 2);
  const std::vector<double> bf = BruteForce(queries, points);
  for (std::size_t i = 0; i < queries.size(); ++i) ASSERT_NEAR(kd[i], bf[i], 1e-12) << i;
  const auto [index, dist] = tree.Nearest(points[123]);
  EXPECT_EQ(index, 123u);
  EXPECT_EQ(dist, 0.0);
  // Metrics from brute force.
  const ReconstructionMetrics m = EvaluateReconstruction(queries, points);
  double acc = 0;
  for (double x : bf) acc += x;
  EXPECT_NEAR(m.accuracy, acc / bf.size(), 1e-12);
  double comp = 0;
  int within5 = 0;
  for (double x : BruteForce(points, queries)) comp += x, within5 += x < 0.05;
  EXPECT_NEAR(m.completeness, comp / points.size(), 1e-12);
  EXPECT_NEAR(m.completion_ratio, double(within5) / points.size(), 1e-12);
}

TEST(ReconstructionEval, AlignmentThenMetrics) {
  const auto gt = BoxGrid();
  const Sim3d gt_from_est(0.5, SO3Exp(Eigen::Vector3d(0.2, 1.0, -0.4)), Eigen::Vector3d(1, 2, 3));
  const auto est = TransformPoints(gt_from_est.Inverse(), gt);
  const auto aligned = TransformPoints(gt_from_est, est);
  const ReconstructionMetrics m = EvaluateReconstruction(aligned, gt);
  EXPECT_LT(m.accuracy, 1e-6);
  EXPECT_DOUBLE_EQ(m.fscore, 1.0);
}

TEST(ReconstructionEval, BadInput) {
  const auto gt = BoxGrid();
  std::vector<Eigen::Vector3f> nan_only(3, Eigen::Vector3f(NAN, 0, 0));
  try {
    EvaluateReconstruction(nan_only, gt);
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("estimated"), std::string::npos);
  }
  EXPECT_THROW(EvaluateReconstruction(gt, {}), Error);
  ReconstructionOptions opt;
  opt.fscore_threshold = -1;
  try {
    opt.Check();
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("--fscore-threshold"), std::string::npos);
  }
  // NaN points are ignored, not counted.
  std::vector<Eigen::Vector3f> with_nan = gt;
  with_nan.push_back(Eigen::Vector3f(NAN, NAN, NAN));
  EXPECT_EQ(EvaluateReconstruction(with_nan, gt).num_est_points, gt.size());
}

TEST(VoxelCentroids, AveragesPerVoxel) {
  VoxelCentroids v(0.1);
  v.Add({0.01, 0.01, 0.01});
  v.Add({0.03, 0.05, 0.09});
  v.Add({0.15, 0.0, 0.0});
  v.Add({-0.05, 0.0, 0.0});
  v.Add({NAN, 0, 0});
  EXPECT_EQ(v.size(), 3u);
  const auto c = v.Centroids();
  ASSERT_EQ(c.size(), 3u);
  bool found = false;
  for (const auto& p : c)
    if ((p - Eigen::Vector3f(0.02f, 0.03f, 0.05f)).norm() < 1e-6) found = true;
  EXPECT_TRUE(found);
  EXPECT_THROW(VoxelCentroids(0.0), Error);
}

}  // namespace
}  // namespace magist3r
