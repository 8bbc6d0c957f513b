#include <cmath>

#include <gtest/gtest.h>

#include "magist3r/util/check.h"

#include "magist3r/frontend/simulated_source.h"
#include "magist3r/frontend/testing_scene.h"
#include "magist3r/frontend/resample.h"

namespace magist3r {
namespace {

WindowInput MakeInput(const AgentSequence& seq, std::vector<int> frames, int window_index = 0) {
  WindowInput in;
  in.sequence = &seq;
  in.frames = frames;
  in.window_index = window_index;
  for (int f : frames) {
    in.rgb.push_back(seq.ReadRgb(f));
    in.depth.push_back(seq.ReadDepth(f));
  }
  return in;
}

TEST(SimulatedSource, StatisticsMatchTheModel) {
  testing::BoxRoomOptions ro;
  ro.width = 160;
  ro.height = 120;
  const auto seq = testing::MakeBoxRoomSequence(ro);
  SimulatedSourceOptions so;
  so.width = 0;  // native, so pixels line up with the ground truth
  so.distortion_amplitude = 0.0;
  so.seed = 3;
  SimulatedSource source(so);

  std::vector<double> log_scales, rel_errors;
  double conf_inlier = 0, conf_outlier = 0;
  int n_in = 0, n_out = 0, outliers = 0, valid = 0;
  for (int w = 0; w < 40; ++w) {
    const WindowInput in = MakeInput(*seq, {w, w + 3}, w);
    const WindowPrediction p = source.Predict(in);
    ASSERT_EQ(p.frames.size(), 2u);
    EXPECT_FALSE(p.metric_scale);
    // Frame 0 is the window frame.
    EXPECT_LT((p.frames[0].window_from_cam.translation).norm(), 1e-12);
    // Scale from the ratio of predicted to true depth (median over pixels).
    std::vector<double> ratios;
    const DepthImage& gt = in.depth[0];
    for (std::size_t i = 0; i < gt.data.size(); ++i)
      if (gt.data[i] > 0) ratios.push_back(p.frames[0].depth.data[i] / gt.data[i]);
    std::nth_element(ratios.begin(), ratios.begin() + ratios.size() / 2, ratios.end());
    const double s = ratios[ratios.size() / 2];
    log_scales.push_back(std::log(s));
    for (std::size_t i = 0; i < gt.data.size(); ++i) {
      if (!(gt.data[i] > 0)) continue;
      ++valid;
      const double e = p.frames[0].depth.data[i] / (s * gt.data[i]) - 1.0;
      if (std::abs(e) > 0.07) {
        ++outliers;
        conf_outlier += p.frames[0].confidence.data[i];
        ++n_out;
      } else {
        rel_errors.push_back(e);
        conf_inlier += p.frames[0].confidence.data[i];
        ++n_in;
      }
    }
    // Focal error around 2 %, principal point at the centre.
    EXPECT_NEAR(p.frames[0].camera.cx, 0.5 * (ro.width - 1), 1e-9);
  }
  double mean = 0, var = 0;
  for (double l : log_scales) mean += l / log_scales.size();
  for (double l : log_scales) var += (l - mean) * (l - mean) / (log_scales.size() - 1);
  EXPECT_NEAR(std::sqrt(var), 0.3, 0.12);  // 40 draws of N(0, 0.3)
  double ev = 0;
  for (double e : rel_errors) ev += e * e / rel_errors.size();
  EXPECT_NEAR(std::sqrt(ev), 0.01, 0.002);  // per-pixel noise 1 %
  // About 1 % outliers; outliers have lower confidence on average.
  EXPECT_NEAR(static_cast<double>(outliers) / valid, 0.01, 0.002);
  EXPECT_LT(conf_outlier / n_out, 0.6 * (conf_inlier / n_in));
}

TEST(SimulatedSource, PointMapsAgreeWithDepthAndPose) {
  const auto seq = testing::MakeBoxRoomSequence();
  SimulatedSourceOptions so;
  so.width = 48;
  SimulatedSource source(so);
  const WindowPrediction p = source.Predict(MakeInput(*seq, {0, 2, 4}));
  for (const FramePrediction& f : p.frames) {
    EXPECT_EQ(f.depth.width, 48);
    EXPECT_EQ(f.depth.height, 36);
    for (int v = 0; v < f.depth.height; v += 7)
      for (int u = 0; u < f.depth.width; u += 5) {
        const float d = f.depth.at(u, v);
        if (!(d > 0)) continue;
        const Eigen::Vector3d expected = f.window_from_cam * f.camera.Unproject(Eigen::Vector2d(u, v), d);
        EXPECT_LT((f.point_map[v * 48 + u].cast<double>() - expected).norm(), 1e-4 * d);
      }
  }
}

TEST(SimulatedSource, DeterministicPerSeedAndWindow) {
  const auto seq = testing::MakeBoxRoomSequence();
  SimulatedSourceOptions so;
  so.width = 32;
  SimulatedSource a(so), b(so);
  const auto in = MakeInput(*seq, {0, 1});
  EXPECT_EQ(a.Predict(in).frames[1].depth.data, b.Predict(in).frames[1].depth.data);
  so.seed = 1;
  SimulatedSource c(so);
  EXPECT_NE(a.Predict(in).frames[1].depth.data, c.Predict(in).frames[1].depth.data);
}

TEST(SimulatedSource, JointWindowsMixFramesOfSeveralAgents) {
  testing::BoxRoomOptions a, b;
  a.name = "agent_a";
  b.name = "agent_b";
  b.start_angle = 1.2;
  const auto sa = testing::MakeBoxRoomSequence(a);
  const auto sb = testing::MakeBoxRoomSequence(b);
  SimulatedSourceOptions so;
  so.width = 0;
  so.rotation_sigma_deg = 0;
  so.translation_sigma_rel = 0;
  SimulatedSource source(so);
  WindowInput in = ReadJointWindow({{sa.get(), 3}, {sb.get(), 5}, {sb.get(), 9}},
                                   /*need_depth=*/true, 1000000);
  const WindowPrediction p = source.Predict(in);
  ASSERT_EQ(p.frames.size(), 3u);
  // Without pose noise the poses are the ground truth of each frame's own
  // sequence in the first frame's camera, up to the window scale.
  const Rigid3d cam0_from_world = sa->GroundTruthWorldFromCam(3)->Inverse();
  const Rigid3d t1 = cam0_from_world * *sb->GroundTruthWorldFromCam(5);
  const Rigid3d t2 = cam0_from_world * *sb->GroundTruthWorldFromCam(9);
  const double s = p.frames[1].window_from_cam.translation.norm() / t1.translation.norm();
  EXPECT_LT(RotationAngle(p.frames[1].window_from_cam.rotation, t1.rotation), 1e-9);
  EXPECT_LT((p.frames[1].window_from_cam.translation - s * t1.translation).norm(), 1e-9);
  EXPECT_LT((p.frames[2].window_from_cam.translation - s * t2.translation).norm(), 1e-9);
  // A list of sequences that does not match the frames is a bug.
  in.frame_sequences.pop_back();
  EXPECT_THROW(source.Predict(in), Error);
}

TEST(SimulatedSource, BadOptions) {
  SimulatedSourceOptions so;
  so.outlier_fraction = 2;
  EXPECT_THROW(SimulatedSource{so}, Error);
}

}  // namespace
}  // namespace magist3r
