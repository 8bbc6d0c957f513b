#include "magist3r/eval/trajectory_eval.h"

#include <cmath>

#include <gtest/gtest.h>

#include "magist3r/geometry/lie.h"
#include "magist3r/util/check.h"

namespace magist3r {
namespace {

const Sim3d kGtFromEst(1.7, SO3Exp(Eigen::Vector3d(0.3, -0.8, 0.5)), Eigen::Vector3d(2, -1, 0.5));

std::vector<Eigen::Vector3d> CubeCorners() {
  std::vector<Eigen::Vector3d> c;
  for (int i = 0; i < 8; ++i) c.emplace_back(i & 1 ? 1.0 : -1.0, i & 2 ? 0.5 : -0.5, i & 4 ? 2.0 : -2.0);
  return c;
}

Eigen::Quaterniond SomeRotation(int i) { return SO3Exp(Eigen::Vector3d(0.1 * i, -0.05 * i, 0.2)); }

// Each cube corner twice in the estimate; the ground truth of the two copies
// is offset by +e_k u_k and -e_k u_k from the exact position. The offsets
// cancel in the mean and in the cross-covariance, so the least-squares
// alignment is exactly the true one and ATE RMSE = sqrt(mean e_k^2).
struct Case {
  Trajectory est, gt;
  double expected_rmse;
};
Case MakeCase(const Sim3d& gt_from_est) {
  Case c;
  const auto corners = CubeCorners();
  const Sim3d est_from_gt = gt_from_est.Inverse();
  double sum_sq = 0;
  int n = 0;
  for (std::size_t k = 0; k < corners.size(); ++k) {
    const double e = 0.01 * (k + 1);  // 1..8 cm
    const Eigen::Vector3d u = Eigen::Vector3d(std::sin(k + 1.0), std::cos(3.0 * k), 0.3 * k).normalized();
    for (int s : {1, -1}) {
      const double t = 0.1 * n;
      const Eigen::Vector3d gt_pos = corners[k] + s * e * u;
      const Rigid3d gt_pose(SomeRotation(n), gt_pos);
      // est pose: the exact corner, mapped into the estimate's frame.
      const Rigid3d exact_gt(SomeRotation(n), corners[k]);
      c.gt.push_back({t, gt_pose});
      c.est.push_back({t, est_from_gt.TransformPose(exact_gt)});
      sum_sq += e * e;
      ++n;
    }
  }
  c.expected_rmse = std::sqrt(sum_sq / n);
  return c;
}

AssociatedTrajectory Assoc(const std::string& name, const Trajectory& est, const Trajectory& gt) {
  return AssociateTrajectories(name, est, gt, AssociationOptions(), name + ".tum");
}

TEST(TrajectoryEval, KnownTransformAndNoiseGiveKnownRmse) {
  for (const AlignmentMode mode : {AlignmentMode::kSim3, AlignmentMode::kSe3}) {
    const Sim3d truth = mode == AlignmentMode::kSim3
                            ? kGtFromEst
                            : Sim3d(1.0, kGtFromEst.rotation, kGtFromEst.translation);
    const Case c = MakeCase(truth);
    const auto t = Assoc("a", c.est, c.gt);
    ASSERT_EQ(t.size(), 16);
    TrajectoryEvalOptions opt;
    opt.alignment = mode;
    const TrajectoryMetrics m = EvaluateTrajectories({t}, opt);
    ASSERT_EQ(m.agents.size(), 1u);
    EXPECT_NEAR(m.agents[0].ate.rmse, c.expected_rmse, 1e-9) << ToString(mode);
    EXPECT_NEAR(m.ate_joint.rmse, c.expected_rmse, 1e-9);
    EXPECT_NEAR(m.agents[0].ate.max, 0.08, 1e-9);
    EXPECT_NEAR(m.agents[0].ate.min, 0.01, 1e-9);
    EXPECT_NEAR(m.joint_gt_from_est.scale, truth.scale, 1e-9);
    EXPECT_LT((m.joint_gt_from_est.translation - truth.translation).norm(), 1e-9);
  }
}

TEST(TrajectoryEval, Se3VersusSim3OnScaledTrajectory) {
  // Estimate = ground truth scaled by 0.5 about its centroid. Sim(3) fits it
  // exactly; SE(3) leaves |1 - s| * (RMS distance to the centroid).
  Trajectory gt, est;
  const auto corners = CubeCorners();
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  for (const auto& p : corners) centroid += p;
  centroid /= corners.size();
  double spread_sq = 0;
  for (std::size_t i = 0; i < corners.size(); ++i) {
    gt.push_back({double(i), Rigid3d(SomeRotation(i), corners[i])});
    est.push_back({double(i), Rigid3d(SomeRotation(i), centroid + 0.5 * (corners[i] - centroid))});
    spread_sq += (corners[i] - centroid).squaredNorm();
  }
  const auto t = Assoc("a", est, gt);
  TrajectoryEvalOptions opt;
  opt.alignment = AlignmentMode::kSim3;
  const auto sim = EvaluateTrajectories({t}, opt);
  EXPECT_LT(sim.ate_joint.rmse, 1e-12);
  EXPECT_NEAR(sim.joint_gt_from_est.scale, 2.0, 1e-12);
  opt.alignment = AlignmentMode::kSe3;
  const auto se = EvaluateTrajectories({t}, opt);
  EXPECT_NEAR(se.ate_joint.rmse, 0.5 * std::sqrt(spread_sq / corners.size()), 1e-9);
  EXPECT_EQ(se.joint_gt_from_est.scale, 1.0);
  opt.alignment = AlignmentMode::kNone;
  const auto none = EvaluateTrajectories({t}, opt);
  EXPECT_NEAR(none.ate_joint.rmse, se.ate_joint.rmse, 1e-9);  // already centred: same as SE(3)
}

TEST(TrajectoryEval, JointAlignmentSeesAgentsThatDisagree) {
  // Two agents, each perfect on its own, but agent b is 1 m off in the
  // estimate's frame: per-agent ATE 0, joint ATE large.
  const Case c = MakeCase(kGtFromEst);
  Trajectory est_b = c.est, gt_b = c.gt;
  for (auto& p : est_b) p.world_from_cam.translation += Eigen::Vector3d(1.0, 0, 0);
  for (auto& p : gt_b) p.world_from_cam.translation += kGtFromEst.scale * (kGtFromEst.rotation * Eigen::Vector3d(3, 0, 0));
  const auto a = Assoc("a", c.est, c.gt), b = Assoc("b", est_b, gt_b);
  const auto m = EvaluateTrajectories({a, b}, TrajectoryEvalOptions());
  ASSERT_EQ(m.agents.size(), 2u);
  EXPECT_NEAR(m.agents[0].ate.rmse, c.expected_rmse, 1e-9);
  EXPECT_NEAR(m.agents[1].ate.rmse, c.expected_rmse, 1e-9);
  EXPECT_GT(m.ate_joint.rmse, 0.5);
  EXPECT_GT(m.agents[1].ate_joint.rmse, 0.5);
  EXPECT_EQ(m.agents[0].errors_joint.size(), 16u);
  // Consistent agents: joint equals per-agent.
  Trajectory gt_b2 = c.gt;
  for (auto& p : gt_b2) p.world_from_cam.translation += kGtFromEst.scale * (kGtFromEst.rotation * Eigen::Vector3d(1, 0, 0));
  const auto m2 = EvaluateTrajectories({a, Assoc("b", est_b, gt_b2)}, TrajectoryEvalOptions());
  EXPECT_LT(m2.ate_joint.rmse, 0.08);
}

TEST(TrajectoryEval, RelativePoseError) {
  Trajectory gt, est;
  const Eigen::Vector3d drift(0.0, 0.0, 0.03);
  const double alpha = 0.5 * M_PI / 180;  // extra yaw per step
  for (int i = 0; i < 20; ++i) {
    gt.push_back({double(i), Rigid3d(Eigen::Quaterniond::Identity(), Eigen::Vector3d(0.2 * i, 0, 0))});
    est.push_back({double(i), Rigid3d(SO3Exp(Eigen::Vector3d(0, i * alpha, 0)),
                                     Eigen::Vector3d(0.2 * i, 0, 0) + i * drift)});
  }
  const auto t = Assoc("a", est, gt);
  const RelativePoseErrors r1 = ComputeRelativePoseErrors(t, Sim3d(), 1);
  ASSERT_EQ(r1.translation.size(), 19u);
  for (double a : r1.rotation_deg) EXPECT_NEAR(a, 0.5, 1e-9);
  // Relative translation of est between i and i+1, in est_i's frame:
  // R_i^T (0.2 x + drift); gt's is 0.2 x; error = |R_i^T (0.2x + d) - 0.2x| in gt_ij's frame.
  for (int i = 0; i < 19; ++i) {
    const Eigen::Matrix3d Ri = SO3Exp(Eigen::Vector3d(0, i * alpha, 0)).toRotationMatrix();
    const Eigen::Vector3d e = Ri.transpose() * (Eigen::Vector3d(0.2, 0, 0) + drift) - Eigen::Vector3d(0.2, 0, 0);
    EXPECT_NEAR(r1.translation[i], e.norm(), 1e-12);
  }
  const RelativePoseErrors r5 = ComputeRelativePoseErrors(t, Sim3d(), 5);
  ASSERT_EQ(r5.rotation_deg.size(), 15u);
  for (double a : r5.rotation_deg) EXPECT_NEAR(a, 2.5, 1e-9);
  // RPE of a perfect but scaled estimate is zero after Sim(3) alignment.
  Trajectory curved;
  for (int i = 0; i < 20; ++i)
    curved.push_back({double(i), Rigid3d(SomeRotation(i), Eigen::Vector3d(0.2 * i, 0.1 * std::sin(i), 0.05 * i * i))});
  Trajectory scaled = curved;
  for (auto& p : scaled) p.world_from_cam.translation *= 0.25;
  TrajectoryEvalOptions opt;
  opt.rpe_delta = 2;
  const auto m = EvaluateTrajectories({Assoc("s", scaled, curved)}, opt);
  EXPECT_LT(m.agents[0].rpe_translation.rmse, 1e-12);
  EXPECT_EQ(m.agents[0].rpe_translation.count, 18);
}

TEST(TrajectoryEval, AssociationByTimestamp) {
  Trajectory gt, est;
  for (int i = 0; i < 10; ++i) gt.push_back({1.0 + 0.1 * i, Rigid3d()});
  // Shuffled and jittered estimate; one far away; two near the same GT stamp.
  est.push_back({1.505, Rigid3d()});  // -> 5
  est.push_back({1.004, Rigid3d()});  // -> 0
  est.push_back({1.009, Rigid3d()});  // also nearest 0 but farther: dropped
  est.push_back({3.0, Rigid3d()});    // nothing within 0.02
  est.push_back({1.79, Rigid3d()});   // -> 8 (dt 0.01)
  AssociationOptions opt;
  const auto pairs = AssociatePoses(est, gt, opt);
  ASSERT_EQ(pairs.size(), 3u);
  EXPECT_EQ(pairs[0], std::make_pair(0, 5));
  EXPECT_EQ(pairs[1], std::make_pair(1, 0));
  EXPECT_EQ(pairs[2], std::make_pair(4, 8));
  opt.max_time_difference = 0.001;
  EXPECT_EQ(AssociatePoses(est, gt, opt).size(), 0u);
}

TEST(TrajectoryEval, AssociationByFrameIndex) {
  Trajectory gt, est;
  for (int i = 0; i < 10; ++i) gt.push_back({double(i), Rigid3d()});
  for (int i : {7, 2, 4, 11}) est.push_back({double(i), Rigid3d()});
  AssociationOptions opt;
  opt.mode = AssociationMode::kFrameIndex;
  const auto pairs = AssociatePoses(est, gt, opt);
  ASSERT_EQ(pairs.size(), 3u);
  EXPECT_EQ(pairs[0], std::make_pair(0, 7));
  EXPECT_EQ(pairs[2], std::make_pair(2, 4));
  est.push_back({2.5, Rigid3d()});
  try {
    AssociatePoses(est, gt, opt, "run/a.tum");
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("run/a.tum"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("integer"), std::string::npos) << e.what();
  }
}

TEST(TrajectoryEval, BadInputErrorsNameFileAndOption) {
  Trajectory gt;
  for (int i = 0; i < 10; ++i) gt.push_back({double(i), Rigid3d()});
  auto message = [](auto fn) {
    try {
      fn();
    } catch (const Error& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  const std::string empty = message(
      [&] { AssociateTrajectories("agent_0", {}, gt, AssociationOptions(), "run/agent_0.tum"); });
  EXPECT_NE(empty.find("run/agent_0.tum"), std::string::npos) << empty;
  EXPECT_NE(empty.find("empty"), std::string::npos) << empty;
  const Trajectory two = {gt[0], gt[1]};
  const std::string few = message(
      [&] { AssociateTrajectories("agent_0", two, gt, AssociationOptions(), "run/agent_0.tum"); });
  EXPECT_NE(few.find("only 2"), std::string::npos) << few;
  EXPECT_NE(few.find("run/agent_0.tum"), std::string::npos) << few;
  const std::string align = message([] { ParseAlignmentMode("sim4", "--align"); });
  EXPECT_NE(align.find("--align"), std::string::npos) << align;
  EXPECT_NE(align.find("sim4"), std::string::npos) << align;
  EXPECT_EQ(ParseAlignmentMode("SE3"), AlignmentMode::kSe3);
  EXPECT_EQ(ParseAssociationMode("index"), AssociationMode::kFrameIndex);
  EXPECT_THROW(ParseAssociationMode("nearest", "--assoc"), Error);
  AssociationOptions bad;
  bad.min_associated = 2;
  EXPECT_NE(message([&] { bad.Check(); }).find("min_associated"), std::string::npos);
  // Collinear positions cannot be aligned: a clear error, not a silent identity.
  Trajectory line;
  for (int i = 0; i < 5; ++i) line.push_back({double(i), Rigid3d(Eigen::Quaterniond::Identity(), Eigen::Vector3d(i, 0, 0))});
  const std::string col = message([&] { EvaluateTrajectories({Assoc("a", line, line)}, {}); });
  EXPECT_NE(col.find("collinear"), std::string::npos) << col;
}

TEST(TrajectoryEval, Stats) {
  const ErrorStats s = ComputeStats({3, 1, 4, 1, 5});
  EXPECT_EQ(s.count, 5);
  EXPECT_DOUBLE_EQ(s.mean, 2.8);
  EXPECT_DOUBLE_EQ(s.median, 3);
  EXPECT_DOUBLE_EQ(s.max, 5);
  EXPECT_DOUBLE_EQ(s.min, 1);
  EXPECT_NEAR(s.rmse, std::sqrt(52.0 / 5), 1e-12);
  EXPECT_NEAR(s.std, std::sqrt(52.0 / 5 - 2.8 * 2.8), 1e-12);
  EXPECT_DOUBLE_EQ(ComputeStats({1, 2, 3, 4}).median, 2.5);
  EXPECT_EQ(ComputeStats({}).count, 0);
}

}  // namespace
}  // namespace magist3r
