// The official pipeline end to end on a generated scene: the simulated source
// (its point maps cut to MAGMA's input size) with synthetic tokens, and MAGMA
// at random weights (the dev configuration's sizes). MAGMA cannot register
// anything, so every window after the first must fail the gates and be placed
// by its anchor frame; the trajectory then rests on the anchors alone and must
// still follow the ground truth. A real test of the fallback path, of the
// per-frame bookkeeping and of the pose graph with anchor edges.
#include <cmath>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "magist3r/frontend/source_factory.h"
#include "magist3r/geometry/umeyama.h"
#include "magist3r/io/dataset.h"
#include "magist3r/nn/magma/magma_runner.h"
#include "magist3r/official/magma_merger.h"
#include "magist3r/official/point_map_features.h"
#include "magist3r/official/reconstructor.h"
#include "magist3r/testing/scene_fixture.h"
#include "magist3r/util/check.h"

namespace magist3r::official {
namespace {

const std::string kParity = std::string(MAGIST3R_SOURCE_DIR) + "/data/magma/parity/";

TEST(OfficialReconstruct, RandomMagmaFailsEveryWindowAndTheAnchorsCarryTheTrajectory) {
  const std::string scene = e2e::GeneratedScene("official_one_room", 1, 1, 120);
  auto dataset = OpenDataset(scene);
  const AgentSequence& seq = *dataset->agents.at(0);
  PointMapSourceOptions so;
  so.name = "simulated";
  so.simulated = SimulatedSourceOptions::Preset("mild");
  so.simulated.width = 0;
  auto points = CreatePointMapSource(so);

  MagmaRunnerOptions mo;
  mo.random_weights = true;
  mo.config = kParity + "dev.json";
  auto runner = MagmaRunner::Create(mo);
  const MagmaConfig& c = runner->config();
  TokenSizes sizes{c.l2w_grid, c.vggt_dim, c.num_pose_tokens, c.salad_dim, 16};
  PointMapFeatureSource features(*points, seq, c.l2w_res, sizes, /*synthetic_tokens=*/true);
  MagmaMerger merger(*runner);

  OfficialOptions o;
  o.res = c.l2w_res;
  std::vector<int> frames;
  for (int f = 0; f < seq.NumFrames(); f += 2) frames.push_back(f);
  const OfficialResult r = Reconstruct(frames, features, merger, o);

  const int windows = static_cast<int>(MakeWindows(static_cast<int>(frames.size()), 10, 7).size());
  ASSERT_EQ(static_cast<int>(r.windows.size()), windows);
  EXPECT_EQ(merger.merges, windows - 1);
  EXPECT_EQ(r.windows[0].placement, "first");
  for (int w = 1; w < windows; ++w) {
    EXPECT_EQ(r.windows[w].placement, "anchor") << "window " << w << ": " << r.windows[w].reason;
    EXPECT_THAT(r.windows[w].reason, ::testing::HasSubstr("inlier ratio"));
    EXPECT_TRUE(r.windows[w].has_anchor);
    EXPECT_FALSE(r.windows[w].references.empty());
  }
  EXPECT_EQ(r.num_anchor_edges, windows - 1);
  EXPECT_EQ(r.num_loop_edges, 0);
  ASSERT_EQ(r.frames.size(), frames.size());

  // The trajectory against the ground truth, up to a Sim(3).
  std::vector<Eigen::Vector3d> est, gt;
  double path = 0;
  Eigen::Vector3d last = Eigen::Vector3d::Zero();
  for (const auto& [f, fr] : r.frames) {
    est.push_back(fr.global_from_cam.topRightCorner<3, 1>());
    gt.push_back(seq.GroundTruthWorldFromCam(f)->translation);
    if (gt.size() > 1) path += (gt.back() - last).norm();
    last = gt.back();
  }
  const Sim3Alignment a = EstimateSim3(est, gt);
  ASSERT_TRUE(a.success);
  double sq = 0;
  for (std::size_t i = 0; i < est.size(); ++i) sq += (a.dst_from_src * est[i] - gt[i]).squaredNorm();
  const double ate = std::sqrt(sq / static_cast<double>(est.size()));
  std::printf("official pipeline, random MAGMA: %d windows placed by anchors, ATE %.2f cm over %.2f m; %s\n",
              windows - 1, 100 * ate, path, r.pose_graph_report.c_str());
  // Anchors chain the windows as a shared-frame Sim(3) does, from one frame's
  // 32x32 points each; measured 6.05 cm over 2.38 m (2.5 %).
  EXPECT_LT(ate, 0.04 * path);

  std::vector<Eigen::Vector3f> cloud;
  std::vector<Eigen::Matrix<std::uint8_t, 3, 1>> colors;
  SampleCloud(r, o, &cloud, &colors);
  EXPECT_GT(cloud.size(), frames.size() * 100);
  EXPECT_EQ(cloud.size(), colors.size());

  // A source without tokens is refused unless synthetic tokens are asked for.
  PointMapFeatureSource strict(*points, seq, c.l2w_res, sizes, /*synthetic_tokens=*/false);
  try {
    strict.Predict({0, 1});
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_THAT(e.what(), ::testing::HasSubstr("gives no 'vggt_tokens'"));
    EXPECT_THAT(e.what(), ::testing::HasSubstr("--synthetic-tokens"));
  }
}

}  // namespace
}  // namespace magist3r::official
