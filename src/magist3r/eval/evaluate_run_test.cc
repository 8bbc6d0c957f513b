// End-to-end evaluation of a run folder against a Replica-layout dataset
// written to disk here (64x48 camera, a wall at z = 6 m).
#include "magist3r/eval/evaluate_run.h"

#include <cmath>
#include <filesystem>
#include <fstream>
#include <random>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "magist3r/eval/report.h"
#include "magist3r/geometry/lie.h"
#include "magist3r/io/camera_json.h"
#include "magist3r/io/image_io.h"
#include "magist3r/io/ply.h"
#include "magist3r/util/check.h"

namespace fs = std::filesystem;

namespace magist3r {
namespace {

constexpr double kWallZ = 6.0;
const PinholeCamera kCamera(40, 40, 31.5, 23.5, 64, 48);
const Sim3d kEstFromGt(0.4, SO3Exp(Eigen::Vector3d(-0.3, 0.6, 0.2)), Eigen::Vector3d(0.5, 1, -2));

std::string Message(const std::function<void()>& fn) {
  try {
    fn();
  } catch (const Error& e) {
    return e.what();
  }
  return "no error";
}

struct Fixture {
  fs::path root, scene, run;
  // Ground-truth poses per agent, and the exact ATE RMSE of the estimate.
  std::vector<std::vector<Rigid3d>> gt_poses;
  std::vector<std::vector<Rigid3d>> est_poses;  // in the estimate's frame
  double rmse_a = 0, rmse_joint = 0;
};

Eigen::Quaterniond LookRotation(int i) { return SO3Exp(Eigen::Vector3d(0.05 * std::sin(i), 0.08 * std::cos(i), 0.1)); }

DepthImage RenderWall(const Rigid3d& world_from_cam) {
  DepthImage d(kCamera.width, kCamera.height, 1, 0.0f);
  const Eigen::Matrix3d R = world_from_cam.RotationMatrix();
  for (int y = 0; y < d.height; ++y)
    for (int x = 0; x < d.width; ++x) {
      const Eigen::Vector3d ray = R * kCamera.Ray(Eigen::Vector2d(x, y));
      const double lambda = (kWallZ - world_from_cam.translation.z()) / ray.z();
      d.at(x, y) = static_cast<float>(lambda);  // z-depth, since ray has unit z in the camera
    }
  return d;
}

void WriteAgent(const fs::path& dir, const std::vector<Rigid3d>& poses) {
  fs::create_directories(dir / "results");
  std::ofstream traj(dir / "traj.txt");
  traj.precision(17);
  for (std::size_t f = 0; f < poses.size(); ++f) {
    char name[64];
    std::snprintf(name, sizeof(name), "frame%06zu.jpg", f);
    RgbImage rgb(kCamera.width, kCamera.height, 3, static_cast<std::uint8_t>(20 * f));
    WriteRgbImage((dir / "results" / name).string(), rgb);
    std::snprintf(name, sizeof(name), "depth%06zu.png", f);
    WriteDepthPng((dir / "results" / name).string(), RenderWall(poses[f]), 6553.5);
    const Eigen::Matrix4d m = poses[f].ToMatrix4();
    for (int r = 0; r < 4; ++r)
      for (int c = 0; c < 4; ++c) traj << m(r, c) << (r == 3 && c == 3 ? "\n" : " ");
  }
}

void WriteEstimate(const std::string& path, const AgentSequence& agent,
                   const std::vector<Rigid3d>& est, bool frame_index = false, double dt = 0) {
  Trajectory t;
  for (int f = 0; f < static_cast<int>(est.size()); ++f)
    t.push_back({(frame_index ? double(f) : agent.Timestamp(f)) + dt, est[f]});
  WriteTumTrajectory(path, t);
}

// Agent a: cube corners, each twice, ground truth offset by +-e_k u_k (the
// offsets cancel in the alignment, so ATE RMSE is known exactly). Agent b: a
// curve, estimate exact.
Fixture MakeFixture(const std::string& name) {
  Fixture fx;
  fx.root = fs::path(::testing::TempDir()) / ("magist3r_eval_" + name);
  fs::remove_all(fx.root);
  fx.scene = fx.root / "scene";
  fx.run = fx.root / "run";
  fs::create_directories(fx.run);
  fx.gt_poses.resize(2);
  fx.est_poses.resize(2);
  double sum_sq = 0;
  int n = 0;
  for (int k = 0; k < 8; ++k) {
    const Eigen::Vector3d corner(k & 1 ? 1.0 : -1.0, k & 2 ? 0.5 : -0.5, k & 4 ? 1.0 : -1.0);
    const double e = 0.005 * (k + 1);
    const Eigen::Vector3d u = Eigen::Vector3d(std::sin(k + 1.0), std::cos(3.0 * k), 0.3 * k).normalized();
    for (int s : {1, -1}) {
      fx.gt_poses[0].push_back(Rigid3d(LookRotation(n), corner + s * e * u));
      fx.est_poses[0].push_back(kEstFromGt.TransformPose(Rigid3d(LookRotation(n), corner)));
      sum_sq += e * e;
      ++n;
    }
  }
  fx.rmse_a = std::sqrt(sum_sq / n);
  for (int i = 0; i < 10; ++i) {
    const Rigid3d p(LookRotation(i + 3), Eigen::Vector3d(0.3 * i - 1.5, 0.2 * std::sin(i), 0.1 * i));
    fx.gt_poses[1].push_back(p);
    fx.est_poses[1].push_back(kEstFromGt.TransformPose(p));
  }
  fx.rmse_joint = std::sqrt(sum_sq / (n + 10));
  WriteAgent(fx.scene / "agent_a", fx.gt_poses[0]);
  WriteAgent(fx.scene / "agent_b", fx.gt_poses[1]);
  WriteCameraJson((fx.scene / "camera.json").string(), kCamera);
  return fx;
}

EvalOptions FastOptions() {
  EvalOptions o;
  o.gt_cloud.frame_stride = 2;
  o.gt_cloud.pixel_stride = 1;
  o.gt_cloud.voxel_size = 0.05;
  o.reconstruction.num_threads = 2;
  return o;
}

TEST(EvaluateRun, EndToEndKnownErrorsAndReports) {
  const Fixture fx = MakeFixture("e2e");
  const auto dataset = OpenDataset(fx.scene.string());
  ASSERT_EQ(dataset->agents.size(), 2u);
  WriteEstimate(AgentTrajectoryPath(fx.run.string(), "agent_a"), dataset->Agent("agent_a"), fx.est_poses[0]);
  WriteEstimate(AgentTrajectoryPath(fx.run.string(), "agent_b"), dataset->Agent("agent_b"), fx.est_poses[1]);
  // The estimated cloud: the ground-truth cloud moved 1 cm off the wall (along
  // its normal), in the estimate's frame.
  const EvalOptions opt = FastOptions();
  const std::vector<Eigen::Vector3f> gt_cloud = BuildGroundTruthCloud(*dataset, opt.gt_cloud);
  ASSERT_GT(gt_cloud.size(), 100u);
  for (const auto& p : gt_cloud) ASSERT_NEAR(p.z(), kWallZ, 1e-3);
  PointCloud est_cloud;
  for (const auto& p : gt_cloud) est_cloud.points.push_back(p + Eigen::Vector3f(0, 0, -0.01f));
  est_cloud.points = TransformPoints(kEstFromGt, est_cloud.points);
  WritePly((fx.run / "map.ply").string(), est_cloud);

  const EvalResult r = EvaluateRun(*dataset, fx.run.string(), opt);
  const TrajectoryMetrics& t = r.trajectory;
  ASSERT_EQ(t.agents.size(), 2u);
  // TUM files store 9 significant digits... the tolerance covers their rounding.
  EXPECT_NEAR(t.agents[0].ate.rmse, fx.rmse_a, 1e-6);
  EXPECT_LT(t.agents[1].ate.rmse, 1e-6);
  EXPECT_NEAR(t.ate_joint.rmse, fx.rmse_joint, 1e-6);
  EXPECT_NEAR(t.joint_gt_from_est.scale, 1.0 / kEstFromGt.scale, 1e-6);
  ASSERT_TRUE(r.reconstruction.has_value());
  EXPECT_NEAR(r.reconstruction->accuracy, 0.01, 5e-4);
  EXPECT_NEAR(r.reconstruction->completeness, 0.01, 5e-4);
  EXPECT_DOUBLE_EQ(r.reconstruction->completion_ratio, 1.0);
  EXPECT_DOUBLE_EQ(r.reconstruction->fscore, 1.0);
  EXPECT_EQ(r.est_cloud_path, (fx.run / "map.ply").string());

  const fs::path out = fx.root / "out";
  WriteEvalReports(r, out.string());
  std::ifstream jf(out / "metrics.json");
  const nlohmann::json j = nlohmann::json::parse(jf);
  EXPECT_EQ(j["alignment"], "sim3");
  EXPECT_NEAR(j["joint"]["ate_rmse_cm"].get<double>(), 100 * fx.rmse_joint, 1e-4);
  EXPECT_EQ(j["agents"].size(), 2u);
  EXPECT_EQ(j["agents"][0]["name"], "agent_a");
  EXPECT_NEAR(j["agents"][0]["ate_rmse_cm"].get<double>(), 100 * fx.rmse_a, 1e-4);
  EXPECT_NEAR(j["reconstruction"]["accuracy_cm"].get<double>(), 1.0, 0.05);
  std::ifstream mf(out / "metrics.md");
  const std::string md((std::istreambuf_iterator<char>(mf)), std::istreambuf_iterator<char>());
  EXPECT_NE(md.find("| agent_a | 16 |"), std::string::npos) << md;
  EXPECT_NE(md.find("all (joint)"), std::string::npos);
  std::ifstream hf(out / "report.html");
  const std::string html((std::istreambuf_iterator<char>(hf)), std::istreambuf_iterator<char>());
  std::size_t svgs = 0;
  for (std::size_t p = html.find("<svg"); p != std::string::npos; p = html.find("<svg", p + 1)) ++svgs;
  EXPECT_EQ(svgs, 2u);
  EXPECT_NE(html.find("agent_b GT"), std::string::npos);
  EXPECT_NE(html.find("stroke-dasharray"), std::string::npos);
  // The wall is at constant z and cameras spread in x and y... the map uses
  // the two axes of largest camera spread: x and z for this trajectory.
  EXPECT_NE(html.find("x [m]"), std::string::npos);

  // SE(3) on a scaled estimate is much worse than Sim(3).
  EvalOptions se3 = opt;
  se3.trajectory.alignment = AlignmentMode::kSe3;
  se3.evaluate_reconstruction = false;
  const EvalResult rs = EvaluateRun(*dataset, fx.run.string(), se3);
  EXPECT_GT(rs.trajectory.ate_joint.rmse, 0.3);
  EXPECT_FALSE(rs.reconstruction.has_value());

  // gt_points.ply in the dataset folder is used in "auto" mode.
  PointCloud shifted;
  for (const auto& p : gt_cloud) shifted.points.push_back(p + Eigen::Vector3f(0, 0, 0.03f));
  WritePly((fx.scene / "gt_points.ply").string(), shifted);
  const EvalResult rp = EvaluateRun(*dataset, fx.run.string(), opt);
  EXPECT_EQ(rp.gt_cloud_origin, (fx.scene / "gt_points.ply").string());
  EXPECT_NEAR(rp.reconstruction->accuracy, 0.04, 5e-4);
  EvalOptions depth = opt;
  depth.gt_cloud_source = "depth";
  EXPECT_NEAR(EvaluateRun(*dataset, fx.run.string(), depth).reconstruction->accuracy, 0.01, 5e-4);
  fs::remove_all(fx.root);
}

TEST(EvaluateRun, FrameIndexAssociation) {
  const Fixture fx = MakeFixture("index");
  const auto dataset = OpenDataset(fx.scene.string());
  WriteEstimate(AgentTrajectoryPath(fx.run.string(), "agent_a"), dataset->Agent("agent_a"), fx.est_poses[0], true);
  WriteEstimate(AgentTrajectoryPath(fx.run.string(), "agent_b"), dataset->Agent("agent_b"), fx.est_poses[1], true);
  EvalOptions opt = FastOptions();
  opt.evaluate_reconstruction = false;
  opt.association.mode = AssociationMode::kFrameIndex;
  const EvalResult r = EvaluateRun(*dataset, fx.run.string(), opt);
  EXPECT_NEAR(r.trajectory.ate_joint.rmse, fx.rmse_joint, 1e-6);
  fs::remove_all(fx.root);
}

TEST(EvaluateRun, BadInputNamesTheFile) {
  const Fixture fx = MakeFixture("bad");
  const auto dataset = OpenDataset(fx.scene.string());
  const std::string run = fx.run.string();
  const std::string path_a = AgentTrajectoryPath(run, "agent_a");
  const std::string path_b = AgentTrajectoryPath(run, "agent_b");
  EvalOptions opt = FastOptions();
  WriteEstimate(path_a, dataset->Agent("agent_a"), fx.est_poses[0]);

  // An agent whose trajectory is missing, empty or matches no ground-truth
  // pose is scored as uncovered (coverage 0, the reason names the file); the
  // run is evaluated on the others.
  opt.evaluate_reconstruction = false;
  auto uncovered = [&](const std::string& expect) {
    const EvalResult r = EvaluateRun(*dataset, run, opt);
    ASSERT_EQ(r.coverage.size(), 2u);
    EXPECT_EQ(r.coverage[0].agent, "agent_a");
    EXPECT_DOUBLE_EQ(r.coverage[0].coverage, 1.0);
    EXPECT_EQ(r.coverage[1].agent, "agent_b");
    EXPECT_EQ(r.coverage[1].covered_frames, 0);
    EXPECT_EQ(r.coverage[1].coverage, 0.0);
    EXPECT_NE(r.coverage[1].note.find(path_b), std::string::npos) << r.coverage[1].note;
    EXPECT_NE(r.coverage[1].note.find(expect), std::string::npos) << r.coverage[1].note;
    // Without run.json, the uncovered agent's frames are its ground-truth
    // frames; the team's coverage counts them.
    EXPECT_EQ(r.coverage[1].evaluated_frames, 10);
    EXPECT_NEAR(r.team_coverage, 16.0 / 26.0, 1e-12);
    ASSERT_EQ(r.trajectory.agents.size(), 1u);
    EXPECT_TRUE(r.has_world_trajectories);
    EXPECT_NE(CoverageSummaryLine(r).find("1 of 2 agents"), std::string::npos) << CoverageSummaryLine(r);
    EXPECT_NE(CoverageSummaryLine(r).find("agent_b"), std::string::npos) << CoverageSummaryLine(r);
    EXPECT_EQ(MetricsToJson(r)["coverage"]["agents"][1]["in_world"], false);
  };
  uncovered("missing trajectory");
  WriteTumTrajectory(path_b, {});
  uncovered("empty");
  // Too few associated poses: timestamps far from the ground truth.
  WriteEstimate(path_b, dataset->Agent("agent_b"), fx.est_poses[1], false, 100.0);
  uncovered("only 0");
  opt.evaluate_reconstruction = true;
  std::string m;
  // No cloud.
  WriteEstimate(path_b, dataset->Agent("agent_b"), fx.est_poses[1]);
  m = Message([&] { EvaluateRun(*dataset, run, opt); });
  EXPECT_NE(m.find("map.ply"), std::string::npos) << m;
  EXPECT_NE(m.find("global.ply"), std::string::npos) << m;
  // global.ply is accepted when map.ply is absent.
  PointCloud c;
  c.points = {{0, 0, 6}, {1, 0, 6}, {0, 1, 6}};
  WritePly((fx.run / "global.ply").string(), c);
  EXPECT_EQ(FindRunCloud(run), (fx.run / "global.ply").string());
  // --gt-cloud ply without gt_points.ply; unknown source.
  opt.gt_cloud_source = "ply";
  m = Message([&] { EvaluateRun(*dataset, run, opt); });
  EXPECT_NE(m.find("gt_points.ply"), std::string::npos) << m;
  opt.gt_cloud_source = "mesh";
  m = Message([&] { EvaluateRun(*dataset, run, opt); });
  EXPECT_NE(m.find("--gt-cloud"), std::string::npos) << m;
  // Missing run folder.
  m = Message([&] { EvaluateRun(*dataset, (fx.root / "nope").string(), FastOptions()); });
  EXPECT_NE(m.find("nope"), std::string::npos) << m;
  fs::remove_all(fx.root);
}

TEST(Report, SvgPlotAndAxes) {
  std::vector<Eigen::Vector3d> pts = {{0, 0, 0}, {5, 0.1, 1}, {2, -0.1, 4}};
  EXPECT_EQ(LargestSpreadAxes(pts), std::make_pair(0, 2));
  pts = {{0, 0, 0}, {0.1, 5, 1}, {-0.1, 2, 4}};
  EXPECT_EQ(LargestSpreadAxes(pts), std::make_pair(1, 2));
  SvgSeries s{"a <b>", "#123456", true, {{0, 0}, {1, 2}, {3, 1}}};
  const std::string svg = SvgLinePlot({s}, "t", "x [m]", "y [m]", true);
  EXPECT_EQ(svg.rfind("<svg", 0), 0u);
  EXPECT_NE(svg.find("</svg>"), std::string::npos);
  EXPECT_NE(svg.find("a &lt;b&gt;"), std::string::npos);
  EXPECT_NE(svg.find("#123456"), std::string::npos);
}

}  // namespace
}  // namespace magist3r

namespace magist3r {
namespace {

TEST(EvaluateRun, ASubsetOfAgentsIsEvaluatedAlone) {
  const Fixture fx = MakeFixture("subset");
  const auto dataset = OpenDataset(fx.scene.string());
  const std::string run = fx.run.string();
  WriteEstimate(AgentTrajectoryPath(run, "agent_a"), dataset->Agent("agent_a"), fx.est_poses[0]);
  EvalOptions opt = FastOptions();
  opt.evaluate_reconstruction = false;
  opt.agents = {"agent_a"};
  const EvalResult r = EvaluateRun(*dataset, run, opt);
  ASSERT_EQ(r.trajectory.agents.size(), 1u);
  EXPECT_EQ(r.trajectory.agents[0].agent, "agent_a");
  opt.agents = {"agent_z"};
  const std::string m = Message([&] { EvaluateRun(*dataset, run, opt); });
  EXPECT_NE(m.find("agent_z"), std::string::npos) << m;
  fs::remove_all(fx.root);
}

TEST(EvaluateRun, AgentsOutsideTheWorldFrameAreUncoveredAndScoredApart) {
  const Fixture fx = MakeFixture("apart");
  const auto dataset = OpenDataset(fx.scene.string());
  const std::string run = fx.run.string();
  WriteEstimate(AgentTrajectoryPath(run, "agent_a"), dataset->Agent("agent_a"), fx.est_poses[0]);
  // agent_b: in its own frame (never linked), and a second part of agent_a
  // and agent_b in component 1 (another frame again).
  const Sim3d other(2.0, SO3Exp(Eigen::Vector3d(0.1, 0.2, 0.3)), Eigen::Vector3d(5, 0, 0));
  std::vector<Rigid3d> b_own;
  for (const Rigid3d& p : fx.est_poses[1]) b_own.push_back(other.TransformPose(p));
  WriteEstimate(AgentTrajectoryPath(run, "agent_b"), dataset->Agent("agent_b"), b_own);
  WriteEstimate((fx.run / "agent_b.component1.tum").string(), dataset->Agent("agent_b"), b_own);
  std::ofstream(fx.run / "run.json") << R"({"agents": {"agent_a": {"in_world": true, "frames_used": 20},
                                                    "agent_b": {"in_world": false, "frames_used": 12}}})";
  EvalOptions opt = FastOptions();
  opt.evaluate_reconstruction = false;
  const EvalResult r = EvaluateRun(*dataset, run, opt);
  ASSERT_EQ(r.coverage.size(), 2u);
  // run.json's frames_used is the denominator: 16 of agent_a's 20 frames.
  EXPECT_EQ(r.coverage[0].evaluated_frames, 20);
  EXPECT_EQ(r.coverage[0].covered_frames, 16);
  EXPECT_EQ(r.coverage[0].frames_origin, "run.json frames_used");
  EXPECT_EQ(r.coverage[1].evaluated_frames, 12);
  EXPECT_EQ(r.coverage[1].covered_frames, 0);
  EXPECT_EQ(r.coverage[1].note, "never linked to the world frame");
  EXPECT_NEAR(r.team_coverage, 16.0 / 32.0, 1e-12);
  // The joint ATE holds agent_a alone; agent_b's exact estimate is scored
  // apart, with its own alignment, in both of its parts.
  ASSERT_EQ(r.trajectory.agents.size(), 1u);
  EXPECT_NEAR(r.trajectory.ate_joint.rmse, fx.rmse_a, 1e-6);
  ASSERT_EQ(r.parts.size(), 2u);
  EXPECT_EQ(r.parts[0].label, "agent_b (own frame)");
  EXPECT_EQ(r.parts[1].label, "component 1");
  for (const PartMetrics& p : r.parts) {
    EXPECT_EQ(p.num_poses, 10);
    EXPECT_LT(p.ate.rmse, 1e-6);
  }
  const std::string md = MetricsMarkdown(r);
  EXPECT_NE(md.find("50.0%"), std::string::npos) << md;
  EXPECT_NE(md.find("component 1"), std::string::npos) << md;
  // No agent in the world frame: no joint ATE, coverage 0, no exception.
  std::ofstream(fx.run / "run.json") << R"({"agents": {"agent_a": {"in_world": false},
                                                    "agent_b": {"in_world": false}}})";
  const EvalResult none = EvaluateRun(*dataset, run, FastOptions());
  EXPECT_FALSE(none.has_world_trajectories);
  EXPECT_EQ(none.team_coverage, 0.0);
  EXPECT_FALSE(none.reconstruction.has_value());
  EXPECT_NE(CoverageSummaryLine(none).find("joint ATE n/a over 0 of 2 agents"), std::string::npos)
      << CoverageSummaryLine(none);
  EXPECT_TRUE(MetricsToJson(none)["joint"].is_null());
  fs::remove_all(fx.root);
}

TEST(EvaluateRun, TheGroundTruthCloudDoesNotDependOnTheScoredAgents) {
  const Fixture fx = MakeFixture("gtcloud");
  const auto dataset = OpenDataset(fx.scene.string());
  const std::string run = fx.run.string();
  WriteEstimate(AgentTrajectoryPath(run, "agent_a"), dataset->Agent("agent_a"), fx.est_poses[0]);
  WriteEstimate(AgentTrajectoryPath(run, "agent_b"), dataset->Agent("agent_b"), fx.est_poses[1]);
  PointCloud c;
  for (int i = 0; i < 50; ++i) c.points.push_back((kEstFromGt * Eigen::Vector3d(0.05 * i, 0.0, kWallZ)).cast<float>());
  WritePly((fx.run / "global.ply").string(), c);
  EvalOptions opt = FastOptions();
  const EvalResult all = EvaluateRun(*dataset, run, opt);
  opt.agents = {"agent_a"};
  const EvalResult one = EvaluateRun(*dataset, run, opt);
  ASSERT_TRUE(all.reconstruction && one.reconstruction);
  EXPECT_GT(all.reconstruction->num_gt_points, 0u);
  EXPECT_EQ(all.reconstruction->num_gt_points, one.reconstruction->num_gt_points);
  EXPECT_NE(all.gt_cloud_origin.find("every agent"), std::string::npos) << all.gt_cloud_origin;
  // 5 cm voxels against a 2 cm F-score threshold: the report says so.
  EXPECT_GT(all.gt_cloud_spacing, 0.02);
  EXPECT_NE(all.gt_cloud_note.find("F-score"), std::string::npos) << all.gt_cloud_note;
  opt.gt_cloud.voxel_size = 0.005;
  opt.reconstruction.fscore_threshold = 0.2;
  EXPECT_EQ(EvaluateRun(*dataset, run, opt).gt_cloud_note, "");
  fs::remove_all(fx.root);
}

}  // namespace
}  // namespace magist3r

namespace magist3r {
namespace {

// Loop scoring from run.json. Cameras look along +z at the wall (z = 6 m, a
// view 9.6 m wide there); views 10 m or more apart in x do not overlap, views
// 0.1 m apart overlap almost fully.
//   agent_a frames at x = 0, 10, 20, 30, 40; keyframes [0, 2, 4, 0], so its
//   submaps are at x = 0, 20, 40, 0 (submap 3 repeats frame 0).
//   agent_b frames at x = 0.1, 40.1, 60; keyframes [0, 1, 2].
// True loops: a0-a3 (intra), a0-b0, a3-b0, a2-b1 (inter). Pairs: 12 inter,
// and a0-a3 the only same-agent pair outside the temporal exclusion (2).
struct LoopFixture {
  fs::path root, scene, run;
};

LoopFixture MakeLoopFixture(const std::string& name) {
  LoopFixture fx;
  fx.root = fs::path(::testing::TempDir()) / ("magist3r_eval_loops_" + name);
  fs::remove_all(fx.root);
  fx.scene = fx.root / "scene";
  fx.run = fx.root / "run";
  fs::create_directories(fx.run);
  const Eigen::Quaterniond forward = Eigen::Quaterniond::Identity();
  const std::vector<Rigid3d> a = {
      Rigid3d(forward, {0, 0, 0}),       Rigid3d(forward, {10, 0.3, 0.2}), Rigid3d(forward, {20, -0.2, 0.1}),
      Rigid3d(forward, {30, 0.1, -0.2}), Rigid3d(forward, {40, 0.2, 0.3})};
  const std::vector<Rigid3d> b = {Rigid3d(forward, {0.1, 0.1, 0}), Rigid3d(forward, {40.1, -0.1, 0.2}),
                                  Rigid3d(forward, {60, 0.3, 0.1})};
  WriteAgent(fx.scene / "agent_a", a);
  WriteAgent(fx.scene / "agent_b", b);
  WriteCameraJson((fx.scene / "camera.json").string(), kCamera);
  const auto dataset = OpenDataset(fx.scene.string());
  WriteEstimate(AgentTrajectoryPath(fx.run.string(), "agent_a"), dataset->Agent("agent_a"), a);
  WriteEstimate(AgentTrajectoryPath(fx.run.string(), "agent_b"), dataset->Agent("agent_b"), b);
  return fx;
}

nlohmann::json Loop(const std::string& qa, int qs, const std::string& ca, int cs, bool accepted) {
  return {{"query", {qa, qs}},           {"candidate", {ca, cs}}, {"score", 0.8},
          {"verified", accepted},        {"accepted", accepted},  {"linked_components", false},
          {"pending", false},            {"free_space_violation", 0.0},
          {"inliers", accepted ? 40 : 3}, {"failure", accepted ? "" : "too few inliers"}};
}

nlohmann::json ServerWithLoops() {
  nlohmann::json server;
  server["submaps"] = 7;
  server["keyframes"] = {{"agent_a", {0, 2, 4, 0}}, {"agent_b", {0, 1, 2}}};
  server["loops"] = {Loop("agent_a", 3, "agent_a", 0, true),    // intra, true
                     Loop("agent_b", 0, "agent_a", 0, true),    // inter, true
                     Loop("agent_a", 1, "agent_b", 2, true),    // inter, false (x 20 vs 60)
                     Loop("agent_a", 2, "agent_b", 1, false)};  // true, but not accepted
  return server;
}

void WriteRunJson(const fs::path& run, const std::string& text) {
  std::ofstream f(run / "run.json");
  f << text;
}

EvalOptions LoopOptions() {
  EvalOptions o = FastOptions();
  o.evaluate_reconstruction = false;
  return o;
}

std::string ReadText(const fs::path& p) {
  std::ifstream f(p);
  return std::string((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
}

TEST(EvaluateRun, LoopPrecisionAndRecallFromRunJson) {
  const LoopFixture fx = MakeLoopFixture("pr");
  const auto dataset = OpenDataset(fx.scene.string());
  nlohmann::json run;
  run["agents"] = {{"agent_a", {{"in_world", true}}}, {"agent_b", {{"in_world", true}}}};
  run["server"] = ServerWithLoops();
  WriteRunJson(fx.run, run.dump(2));

  const EvalResult r = EvaluateRun(*dataset, fx.run.string(), LoopOptions());
  ASSERT_TRUE(r.loops.has_value()) << r.loops_note;
  ASSERT_TRUE(r.inter_agent_loops.has_value());
  const LoopEvaluation& all = *r.loops;
  EXPECT_EQ(all.num_pairs, 13);
  EXPECT_EQ(all.true_loops, 4);
  EXPECT_EQ(all.detected, 3);
  EXPECT_EQ(all.true_positives, 2);
  EXPECT_EQ(all.false_positives, 1);
  EXPECT_NEAR(all.precision, 2.0 / 3, 1e-12);
  EXPECT_NEAR(all.recall, 0.5, 1e-12);
  const LoopEvaluation& inter = *r.inter_agent_loops;
  EXPECT_EQ(inter.num_pairs, 12);
  EXPECT_EQ(inter.true_loops, 3);
  EXPECT_EQ(inter.detected, 2);
  EXPECT_EQ(inter.true_positives, 1);
  EXPECT_EQ(inter.false_positives, 1);
  EXPECT_NEAR(inter.precision, 0.5, 1e-12);
  EXPECT_NEAR(inter.recall, 1.0 / 3, 1e-12);
  ASSERT_EQ(inter.false_positive_pairs.size(), 1u);
  EXPECT_EQ(inter.false_positive_pairs[0].submap_a, 1);
  EXPECT_EQ(LoopSummaryLine(r),
            "loops: inter-agent precision 0.500 (1/2), recall 0.333 (1/3) at overlap >= 0.3");

  const fs::path out = fx.root / "out";
  WriteEvalReports(r, out.string());
  const nlohmann::json j = nlohmann::json::parse(ReadText(out / "metrics.json"));
  ASSERT_TRUE(j["loops"].is_object()) << j.dump(2);
  EXPECT_EQ(j["loops"]["all"]["pairs"], 13);
  EXPECT_EQ(j["loops"]["all"]["true_positives"], 2);
  EXPECT_EQ(j["loops"]["inter_agent"]["true_loops"], 3);
  EXPECT_EQ(j["loops"]["inter_agent"]["detected"], 2);
  EXPECT_EQ(j["loops"]["inter_agent"]["false_positives"], 1);
  EXPECT_NEAR(j["loops"]["inter_agent"]["precision"].get<double>(), 0.5, 1e-12);
  EXPECT_NEAR(j["loops"]["inter_agent"]["recall"].get<double>(), 1.0 / 3, 1e-12);
  EXPECT_NEAR(j["loops"]["all"]["min_overlap"].get<double>(), 0.3, 1e-12);
  const std::string md = ReadText(out / "metrics.md");
  EXPECT_NE(md.find("| inter-agent | 12 | 3 | 2 | 1 | 1 | 50.0% | 33.3% |"), std::string::npos) << md;
  EXPECT_NE(ReadText(out / "report.html").find("<h2>Loops</h2>"), std::string::npos);

  EXPECT_FALSE(r.inter_agent_window_loops.has_value()) << "no server.window_ends, no window scoring";
  EXPECT_FALSE(j["loops"].contains("inter_agent_windows"));

  // With the windows' ends: agent_a's submap 1 spans frames 2-4 (x = 20 to
  // 40), agent_b's submap 2 frames 1-2 (x = 40.1 to 60), so a1-b1, a1-b2
  // and a2-b2 become true loops too, and the accepted a1-b2 a true positive.
  run["server"]["window_ends"] = {{"agent_a", {{0, 0}, {2, 4}, {4, 4}, {0, 0}}},
                                  {"agent_b", {{0, 0}, {1, 1}, {1, 2}}}};
  WriteRunJson(fx.run, run.dump(2));
  const EvalResult w = EvaluateRun(*dataset, fx.run.string(), LoopOptions());
  ASSERT_TRUE(w.inter_agent_window_loops.has_value()) << w.loops_note;
  EXPECT_EQ(w.inter_agent_window_loops->true_loops, 6);
  EXPECT_EQ(w.inter_agent_window_loops->true_positives, 2);
  EXPECT_EQ(w.inter_agent_window_loops->false_positives, 0);
  // The keyframe scoring is unchanged by them.
  EXPECT_EQ(w.inter_agent_loops->true_loops, 3);
  EXPECT_EQ(w.inter_agent_loops->false_positives, 1);
  EXPECT_EQ(w.loops->true_loops, 4);
  EXPECT_EQ(MetricsToJson(w)["loops"]["inter_agent_windows"]["true_loops"], 6);
  run["server"].erase("window_ends");
  WriteRunJson(fx.run, run.dump(2));

  // A stricter overlap threshold keeps the near-identical views as loops.
  EvalOptions strict = LoopOptions();
  strict.loops.min_overlap = 0.8;
  EXPECT_EQ(EvaluateRun(*dataset, fx.run.string(), strict).loops->true_loops, 4);
  // Switched off.
  EvalOptions off = LoopOptions();
  off.evaluate_loops = false;
  EXPECT_FALSE(EvaluateRun(*dataset, fx.run.string(), off).loops.has_value());
  fs::remove_all(fx.root);
}

TEST(EvaluateRun, RunWithoutServerHasNoLoopMetrics) {
  const LoopFixture fx = MakeLoopFixture("noserver");
  const auto dataset = OpenDataset(fx.scene.string());
  // No run.json at all.
  EvalResult r = EvaluateRun(*dataset, fx.run.string(), LoopOptions());
  EXPECT_FALSE(r.loops.has_value());
  EXPECT_FALSE(r.inter_agent_loops.has_value());
  // A --no-fusion run: no server section.
  WriteRunJson(fx.run, R"({"agents": {"agent_a": {"in_world": true}, "agent_b": {"in_world": false}}})");
  r = EvaluateRun(*dataset, fx.run.string(), LoopOptions());
  EXPECT_FALSE(r.loops.has_value());
  EXPECT_FALSE(r.inter_agent_loops.has_value());
  EXPECT_EQ(LoopSummaryLine(r), "");
  EXPECT_TRUE(MetricsToJson(r)["loops"].is_null());
  EXPECT_EQ(MetricsMarkdown(r).find("Loops"), std::string::npos);
  // A server section written before keyframes were listed.
  nlohmann::json server = ServerWithLoops();
  server.erase("keyframes");
  WriteRunJson(fx.run, nlohmann::json{{"server", server}}.dump());
  EXPECT_FALSE(EvaluateRun(*dataset, fx.run.string(), LoopOptions()).loops.has_value());
  fs::remove_all(fx.root);
}

TEST(EvaluateRun, MalformedRunJsonNamesTheFile) {
  const LoopFixture fx = MakeLoopFixture("malformed");
  const auto dataset = OpenDataset(fx.scene.string());
  const std::string path = (fx.run / "run.json").string();
  auto message = [&](const std::string& text) {
    WriteRunJson(fx.run, text);
    return Message([&] { EvaluateRun(*dataset, fx.run.string(), LoopOptions()); });
  };
  std::string m = message("{\"server\": {\"keyframes\": ");
  EXPECT_NE(m.find(path), std::string::npos) << m;
  EXPECT_NE(m.find("not valid JSON"), std::string::npos) << m;

  nlohmann::json server = ServerWithLoops();
  server["keyframes"]["agent_a"] = {0, "two", 4};
  m = message(nlohmann::json{{"server", server}}.dump());
  EXPECT_NE(m.find(path), std::string::npos) << m;
  EXPECT_NE(m.find("server.keyframes.agent_a[1]"), std::string::npos) << m;

  server = ServerWithLoops();
  server["keyframes"] = {0, 1};
  m = message(nlohmann::json{{"server", server}}.dump());
  EXPECT_NE(m.find(path), std::string::npos) << m;
  EXPECT_NE(m.find("server.keyframes must be an object"), std::string::npos) << m;

  server = ServerWithLoops();
  server["window_ends"] = {{"agent_a", {{0, 0}, {2, 1}, {4, 4}, {0, 0}}}, {"agent_b", {{0, 0}, {1, 2}, {2, 2}}}};
  m = message(nlohmann::json{{"server", server}}.dump());
  EXPECT_NE(m.find(path), std::string::npos) << m;
  EXPECT_NE(m.find("server.window_ends.agent_a[1]"), std::string::npos) << m;
  server["window_ends"]["agent_a"] = {{0, 0}, {2, 4}, {4, 4}, {0, 0}};
  server["window_ends"]["agent_b"] = {{0, 0}};
  m = message(nlohmann::json{{"server", server}}.dump());
  EXPECT_NE(m.find("server.window_ends.agent_b must list one [first, last] per submap"), std::string::npos) << m;

  server = ServerWithLoops();
  server["loops"][2]["candidate"] = {"agent_b", 7};
  m = message(nlohmann::json{{"server", server}}.dump());
  EXPECT_NE(m.find(path), std::string::npos) << m;
  EXPECT_NE(m.find("server.loops[2].candidate"), std::string::npos) << m;
  EXPECT_NE(m.find("submap 7"), std::string::npos) << m;

  server = ServerWithLoops();
  server["loops"][0]["query"] = "agent_a/3";
  m = message(nlohmann::json{{"server", server}}.dump());
  EXPECT_NE(m.find("server.loops[0].query"), std::string::npos) << m;

  server = ServerWithLoops();
  server.erase("loops");
  m = message(nlohmann::json{{"server", server}}.dump());
  EXPECT_NE(m.find("server.loops"), std::string::npos) << m;

  // A keyframe beyond the dataset's frames: a run of another dataset.
  server = ServerWithLoops();
  server["keyframes"]["agent_b"] = {0, 1, 9};
  m = message(nlohmann::json{{"server", server}}.dump());
  EXPECT_NE(m.find(path), std::string::npos) << m;
  EXPECT_NE(m.find("server.keyframes.agent_b[2] is frame 9"), std::string::npos) << m;
  fs::remove_all(fx.root);
}

}  // namespace
}  // namespace magist3r

namespace magist3r {
namespace {

// The linkable bound: agent_b is deliberately not co-visible with agent_a (the
// world agent) in the dataset's overlap.json; agent_a alone is linkable.
TEST(EvaluateRun, LinkableBoundFromTheDatasetsCovisibilityGraph) {
  const Fixture fx = MakeFixture("linkable");
  const auto dataset = OpenDataset(fx.scene.string());
  const std::string run = fx.run.string();
  WriteEstimate(AgentTrajectoryPath(run, "agent_a"), dataset->Agent("agent_a"), fx.est_poses[0]);
  EvalOptions opt = FastOptions();
  opt.evaluate_reconstruction = false;
  const fs::path overlap = fx.scene / "overlap.json";

  // No overlap.json: the bound is unknown, and said so.
  {
    const EvalResult r = EvaluateRun(*dataset, run, opt);
    EXPECT_FALSE(r.linkable.known);
    EXPECT_NE(CoverageSummaryLine(r).find("linkable bound unknown"), std::string::npos) << CoverageSummaryLine(r);
    const auto j = MetricsToJson(r);
    EXPECT_EQ(j["coverage"]["linkable_bound"]["known"], false);
    EXPECT_TRUE(j["coverage"]["linkable_bound"]["bound"].is_null());
    EXPECT_TRUE(j["coverage"]["agents"][0]["linkable"].is_null());
    EXPECT_NE(MetricsMarkdown(r).find("Linkable bound unknown"), std::string::npos);
  }
  // An overlap.json from before co-visibility was measured: unknown too.
  { std::ofstream(overlap) << R"({"fraction": [0.5, 0.5]})"; }
  EXPECT_FALSE(EvaluateRun(*dataset, run, opt).linkable.known);

  // agent_a (16 frames) is linkable, agent_b (10 frames) is not.
  {
    std::ofstream(overlap) << R"({"covisibility": {"graph": {"edges": [], "connected": false,
        "component": [0, 1], "linked_to_first": ["agent_a"]}}})";
  }
  {
    const EvalResult r = EvaluateRun(*dataset, run, opt);
    ASSERT_TRUE(r.linkable.known);
    EXPECT_EQ(r.linkable.world_agent, "agent_a");
    EXPECT_EQ(r.linkable.linkable_agents, std::vector<std::string>{"agent_a"});
    EXPECT_EQ(r.linkable.linkable_frames, 16);
    EXPECT_NEAR(r.linkable.bound, 16.0 / 26.0, 1e-12);
    EXPECT_NEAR(r.team_coverage, 16.0 / 26.0, 1e-12);
    // The run placed every linkable frame: all of the bound.
    EXPECT_NEAR(r.linkable.coverage_of_bound, 1.0, 1e-12);
    EXPECT_TRUE(r.coverage[0].linkable);
    EXPECT_FALSE(r.coverage[1].linkable);
    const std::string line = CoverageSummaryLine(r);
    EXPECT_NE(line.find("coverage 61.5 %"), std::string::npos) << line;
    EXPECT_NE(line.find("linkable bound 61.5 % (1 of 2 agents co-visible with agent_a), 100.0 % of the bound"),
              std::string::npos)
        << line;
    const auto j = MetricsToJson(r);
    const auto& b = j["coverage"]["linkable_bound"];
    EXPECT_EQ(b["known"], true);
    EXPECT_EQ(b["agents"], nlohmann::json::array({"agent_a"}));
    EXPECT_NEAR(b["bound"].get<double>(), 16.0 / 26.0, 1e-12);
    EXPECT_NEAR(b["coverage_of_bound"].get<double>(), 1.0, 1e-12);
    EXPECT_EQ(j["coverage"]["agents"][1]["linkable"], false);
    const std::string md = MetricsMarkdown(r);
    EXPECT_NE(md.find("1 of 2 agents, 61.5% of the frames; coverage relative to the bound **100.0%**"),
              std::string::npos)
        << md;
    EXPECT_NE(ReportHtml(r).find("coverage relative to the bound <b>100.0%</b>"), std::string::npos);
  }
  // Both linkable: the bound is every frame, coverage of it the plain coverage.
  { std::ofstream(overlap) << R"({"covisibility": {"graph": {"linked_to_first": ["agent_a", "agent_b"]}}})"; }
  {
    const EvalResult r = EvaluateRun(*dataset, run, opt);
    EXPECT_NEAR(r.linkable.bound, 1.0, 1e-12);
    EXPECT_NEAR(r.linkable.coverage_of_bound, 16.0 / 26.0, 1e-12);
  }
  // Malformed: an error naming the file.
  { std::ofstream(overlap) << R"({"covisibility": {"graph": {"linked_to_first": "agent_a"}}})"; }
  EXPECT_NE(Message([&] { EvaluateRun(*dataset, run, opt); }).find(overlap.string()), std::string::npos);
  { std::ofstream(overlap) << R"({"covisibility": {"graph": {"linked_to_first": ["agent_b"]}}})"; }
  EXPECT_NE(Message([&] { EvaluateRun(*dataset, run, opt); }).find("world agent"), std::string::npos);
  { std::ofstream(overlap) << "{"; }
  EXPECT_NE(Message([&] { EvaluateRun(*dataset, run, opt); }).find(overlap.string()), std::string::npos);
  fs::remove_all(fx.root);
}

}  // namespace
}  // namespace magist3r
