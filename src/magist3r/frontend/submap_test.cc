#include <algorithm>
#include <cmath>
#include <vector>

#include <gtest/gtest.h>

#include "magist3r/util/check.h"

#include "magist3r/frontend/simulated_source.h"
#include "magist3r/frontend/submap.h"
#include "magist3r/testing/testing_scene.h"

namespace magist3r {
namespace {

WindowPrediction Predict(const AgentSequence& seq, const Window& w, const SimulatedSourceOptions& so) {
  WindowInput in;
  in.sequence = &seq;
  in.frames = w.frames;
  for (int f : w.frames) {
    in.rgb.push_back(seq.ReadRgb(f));
    in.depth.push_back(seq.ReadDepth(f));
  }
  SimulatedSource source(so);
  return source.Predict(in);
}

Submap MakeSubmap(const AgentSequence& seq, const Window& w, const SubmapOptions& opt) {
  SimulatedSourceOptions so;
  so.width = 64;
  return BuildSubmap(Predict(seq, w, so), w, seq, {w.frames.back()}, opt, 0);
}

TEST(BuildSubmap, FiltersByConfidencePercentileAndKeepsDenseFrames) {
  const auto seq = testing::MakeBoxRoomSequence();
  Window w;
  w.frames = {0, 2, 4, 6, 8};
  w.keyframe = 2;
  SubmapOptions opt;
  opt.max_points = 1000000;
  opt.voxel_fraction = 1e-6;  // effectively no downsampling
  opt.min_voxel_frames = 1;   // (so every voxel holds one point of one frame)
  const Submap s = MakeSubmap(*seq, w, opt);
  ASSERT_EQ(s.frames.size(), 5u);
  EXPECT_EQ(s.Keyframe().frame, 4);
  // Dense data: the keyframe and the requested last frame only.
  ASSERT_EQ(s.dense.size(), 2u);
  EXPECT_NE(s.Dense(4), nullptr);
  EXPECT_NE(s.Dense(8), nullptr);
  EXPECT_EQ(s.Dense(0), nullptr);
  // 25th percentile: about 75 % of the 5*64*48 pixels survive.
  const double kept = static_cast<double>(s.points.size()) / (5 * 64 * 48);
  EXPECT_NEAR(kept, 0.75, 0.03);
  for (float c : s.points.confidence) EXPECT_GE(c, s.confidence_threshold);
  EXPECT_GT(s.median_depth, 0);
}

// Depth outliers of single pixels (a tenth of the pixels, 10 % to 100 % off)
// float in front of and behind the box's walls; kept only where three frames
// put a point, few points float in front of what the keyframe saw.
TEST(BuildSubmap, PointsThatOnlyOneFrameSupportsAreDropped) {
  testing::BoxRoomOptions room;
  room.width = 320;  // a pixel footprint well under the outliers' 10 % or more
  room.height = 240;
  const auto seq = testing::MakeBoxRoomSequence(room);
  Window w;
  w.frames = {0, 1, 2, 3, 4, 5};
  w.keyframe = 2;
  SimulatedSourceOptions so = SimulatedSourceOptions::Preset("mild");
  so.width = 0;
  so.difficulty_gain = 0;
  so.outlier_fraction = 0.1;
  SubmapOptions opt;
  opt.confidence_percentile = 0;
  // The share of the points the keyframe sees that float in front of what it
  // saw (nearer than 90 % of the median depth of the 3x3 pixels around).
  auto floating_share = [&](const Submap& s) {
    const DenseFrame& kf = *s.Dense(s.Keyframe().frame);
    const Rigid3d cam_from_submap = kf.submap_from_cam.Inverse();
    int seen = 0, floating = 0;
    for (const Eigen::Vector3f& p : s.points.points) {
      const Eigen::Vector3d c = cam_from_submap * p.cast<double>();
      if (c.z() <= 0) continue;
      const Eigen::Vector2d uv = kf.camera.Project(c);
      const int u = static_cast<int>(std::lround(uv.x())), v = static_cast<int>(std::lround(uv.y()));
      if (u < 1 || v < 1 || u >= kf.depth.width - 1 || v >= kf.depth.height - 1) continue;
      std::vector<float> d;
      for (int dv = -1; dv <= 1; ++dv)
        for (int du = -1; du <= 1; ++du) d.push_back(kf.depth.at(u + du, v + dv));
      std::nth_element(d.begin(), d.begin() + 4, d.end());
      ++seen;
      floating += c.z() < 0.9 * d[4];
    }
    return static_cast<double>(floating) / std::max(1, seen);
  };
  opt.min_voxel_frames = 1;
  const Submap all = BuildSubmap(Predict(*seq, w, so), w, *seq, {}, opt, 0);
  opt.min_voxel_frames = 3;
  const Submap supported = BuildSubmap(Predict(*seq, w, so), w, *seq, {}, opt, 0);
  EXPECT_GT(floating_share(all), 0.02);
  EXPECT_LT(floating_share(supported), 0.25 * floating_share(all));
  EXPECT_GT(supported.points.size(), all.points.size() / 3);
}

TEST(BuildSubmap, PointBudgetBoundsMemory) {
  const auto seq = testing::MakeBoxRoomSequence();
  Window w;
  w.frames = {0, 1, 2, 3};
  w.keyframe = 2;
  SubmapOptions opt;
  opt.max_points = 500;
  Submap s = MakeSubmap(*seq, w, opt);
  EXPECT_LE(s.points.size(), 500u);
  const std::size_t before = s.MemoryBytes();
  s.DropDenseExceptKeyframe();
  EXPECT_EQ(s.dense.size(), 1u);
  EXPECT_LT(s.MemoryBytes(), before);
}

TEST(SubmapOptions, CheckNamesTheField) {
  SubmapOptions o;
  o.confidence_percentile = 100;
  try {
    o.Check();
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("--conf-percentile"), std::string::npos);
  }
}

}  // namespace
}  // namespace magist3r
