// End to end, one agent: generated scene -> simulated or rgbd source ->
// windows -> submaps -> intra-agent merging -> outputs -> evaluation.
#include <cstdio>
#include <filesystem>

#include <gtest/gtest.h>

#include "magist3r/eval/evaluate_run.h"
#include "magist3r/io/dataset.h"
#include "magist3r/map/reconstruction.h"
#include "magist3r/testing/scene_fixture.h"

namespace magist3r {
namespace {

struct Outcome {
  double ate_cm = 0;
  double accuracy_cm = 0;
  double completeness_cm = 0;
  double path_m = 0;
  int segments = 0;
};

Outcome RunAndEvaluate(const std::string& scene, const std::string& source, const std::string& align,
                       const std::string& out_name, int ricp_iterations = 100000,
                       double ricp_voxel_relative = 0.03) {
  const auto dataset = OpenDataset(scene);
  RunOptions opt;
  opt.source.name = source;
  opt.source.simulated.width = 0;  // native 256x144
  opt.pipeline.aligner_name = align;
  opt.pipeline.progress = false;
  opt.pipeline.aligner.ricp_max_iterations = ricp_iterations;
  opt.pipeline.aligner.ricp_voxel_relative = ricp_voxel_relative;
  const RunResult result = ReconstructAgents(*dataset, {"agent_0"}, opt);
  const std::string out = e2e::TempFolder(out_name);
  WriteRunOutputs(out, result, opt, nlohmann::json::object());

  EvalOptions eopt;
  eopt.agents = {"agent_0"};
  eopt.gt_cloud.frame_stride = 10;
  eopt.gt_cloud.pixel_stride = 2;
  const EvalResult eval = EvaluateRun(*dataset, out, eopt);
  Outcome o;
  o.ate_cm = 100 * eval.trajectory.agents.at(0).ate.rmse;
  o.accuracy_cm = 100 * eval.reconstruction->accuracy;
  o.completeness_cm = 100 * eval.reconstruction->completeness;
  o.segments = result.agents[0].map->NumSegments();
  const Trajectory gt = GroundTruthTrajectory(dataset->Agent("agent_0"), AssociationMode::kTimestamp);
  for (std::size_t i = 1; i < gt.size(); ++i)
    o.path_m += (gt[i].world_from_cam.translation - gt[i - 1].world_from_cam.translation).norm();
  std::printf("%s/%s: ATE %.2f cm over %.1f m, accuracy %.2f cm, completeness %.2f cm, %d segment(s)\n",
              source.c_str(), align.c_str(), o.ate_cm, o.path_m, o.accuracy_cm, o.completeness_cm,
              o.segments);
  return o;
}

// 300 frames (10 s of video) are a walk of about 6 m through two rooms
// (the walker slows down to turn and look around): 7 windows of 10 frames
// taken every 5th frame. The simulated source (default `vggt-like` model)
// errs per frame by ~0.6 deg and 2 % of the window's extent in pose, with
// drifting rotation-rate and scale biases, and by a few per cent in depth
// (more on plain walls, grazing floors and edges); chained over the windows,
// drift of 1-2 % of the path is what such errors give (VGGT-Long-style
// chaining reports the same order), so 2 % of the path (about 13 cm here;
// measured: 5.3 cm) is a bound with margin. Accuracy: depth errors of 3-8 %
// at ~2 m plus the drift; measured 18.9 cm, the mean must stay under 30 cm
// (it was 9.5 cm under the old error model, which knew its own errors).
TEST(SingleAgent, SimulatedOverlapStaysWithinBounds) {
  const std::string scene = e2e::GeneratedScene("two_rooms", 2, 1, 300);
  const Outcome o = RunAndEvaluate(scene, "simulated", "overlap", "sim_overlap");
  EXPECT_EQ(o.segments, 1);
  EXPECT_LT(o.ate_cm, 2.0 * o.path_m);  // 2 % of the path, in cm
  EXPECT_LT(o.accuracy_cm, 30.0);
  EXPECT_LT(o.completeness_cm, 20.0);
}

// Where windows overlap, the closed form on the shared frames uses exact
// pixel correspondences; RICP must find them from FPFH features on noisy,
// differently scaled clouds. Overlap must be more accurate.
TEST(SingleAgent, OverlapBeatsRicpWhereWindowsOverlap) {
  const std::string scene = e2e::GeneratedScene("two_rooms", 2, 1, 300);
  const Outcome overlap = RunAndEvaluate(scene, "simulated", "overlap", "sim_overlap2");
  // Fewer RANSAC iterations and a coarser feature voxel than the defaults
  // keep the test short: the FPFH matching (nearest neighbours in 33
  // dimensions, where a KD-tree is close to brute force) grows with the
  // square of the points, and at a voxel of 3 % of the depth this test took
  // over 15 minutes on 2 cores. RICP's error here (~40 cm) is far from
  // overlap's (~3 cm) either way.
  const Outcome ricp = RunAndEvaluate(scene, "simulated", "ricp", "sim_ricp", 10000, 0.06);
  EXPECT_LT(overlap.ate_cm, ricp.ate_cm);
}

// The rgbd source tracks with real RGB-D odometry (Open3D, every video frame)
// on the rendered frames and merges with SE(3). Frame-to-frame odometry at
// 256x144 (1 px is ~1.5 cm at 2 m) drifts like a random walk of a few mm per
// frame: ~1 % of the path (measured 7.6 cm over 6.4 m on 300 frames), so 2 %
// of the path bounds the ATE; a heading error of ~1 deg moves wall points
// 3-4 m away by ~6 cm, so the mean map accuracy must stay under 20 cm.
TEST(SingleAgent, RgbdOverlapStaysWithinBounds) {
  const std::string scene = e2e::GeneratedScene("one_room_short", 1, 1, 150);
  const Outcome o = RunAndEvaluate(scene, "rgbd", "overlap", "rgbd_overlap");
  EXPECT_EQ(o.segments, 1);
  EXPECT_LT(o.ate_cm, 2.0 * o.path_m);
  EXPECT_LT(o.accuracy_cm, 20.0);
}

}  // namespace
}  // namespace magist3r
