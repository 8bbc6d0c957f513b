#include <cmath>

#include <gtest/gtest.h>

#include "magist3r/frontend/rgbd_source.h"
#include "magist3r/testing/testing_scene.h"
#include "magist3r/util/check.h"

namespace magist3r {
namespace {

TEST(RgbdSource, OdometryRecoversWindowPoses) {
  testing::BoxRoomOptions ro;
  ro.width = 160;
  ro.height = 120;
  const auto seq = testing::MakeBoxRoomSequence(ro);
  RgbdSource source(RgbdSourceOptions{});
  WindowInput in;
  in.sequence = seq.get();
  in.frames = {10, 11, 12, 13, 14};
  for (int f : in.frames) {
    in.rgb.push_back(seq->ReadRgb(f));
    in.depth.push_back(seq->ReadDepth(f));
  }
  const WindowPrediction p = source.Predict(in);
  EXPECT_TRUE(p.metric_scale);
  ASSERT_EQ(p.frames.size(), 5u);
  const Rigid3d cam0_from_world = seq->GroundTruthWorldFromCam(10)->Inverse();
  for (std::size_t i = 1; i < p.frames.size(); ++i) {
    const Rigid3d truth = cam0_from_world * *seq->GroundTruthWorldFromCam(in.frames[i]);
    const Rigid3d& est = p.frames[i].window_from_cam;
    EXPECT_LT((est.translation - truth.translation).norm(), 0.01) << "frame " << i;
    EXPECT_LT(RotationAngle(est.rotation, truth.rotation), 0.5 * M_PI / 180) << "frame " << i;
  }
  EXPECT_EQ(source.failed_steps(), 0);
  // Confidence: positive where depth is valid, lower far away.
  const auto& f = p.frames[2];
  for (std::size_t i = 0; i < f.depth.data.size(); ++i) {
    if (f.depth.data[i] > 0) EXPECT_GT(f.confidence.data[i], 1.0f);
  }
}

TEST(RgbdSource, WithoutDepthIsAnError) {
  const auto seq = testing::MakeBoxRoomSequence();
  RgbdSource source(RgbdSourceOptions{});
  WindowInput in;
  in.sequence = seq.get();
  in.frames = {0, 1};
  in.rgb = {seq->ReadRgb(0), seq->ReadRgb(1)};
  try {
    source.Predict(in);
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("needs depth"), std::string::npos);
  }
}

TEST(RgbdSource, BadOptions) {
  RgbdSourceOptions o;
  o.max_depth = -1;
  EXPECT_THROW(RgbdSource{o}, Error);
}

}  // namespace
}  // namespace magist3r
