#include <gtest/gtest.h>

#include "magist3r/util/check.h"

#include "magist3r/frontend/simulated_source.h"
#include "magist3r/frontend/submap.h"
#include "magist3r/testing/testing_scene.h"

namespace magist3r {
namespace {

Submap MakeSubmap(const AgentSequence& seq, const Window& w, const SubmapOptions& opt) {
  WindowInput in;
  in.sequence = &seq;
  in.frames = w.frames;
  for (int f : w.frames) {
    in.rgb.push_back(seq.ReadRgb(f));
    in.depth.push_back(seq.ReadDepth(f));
  }
  SimulatedSourceOptions so;
  so.width = 64;
  SimulatedSource source(so);
  return BuildSubmap(source.Predict(in), w, seq, {w.frames.back()}, opt, 0);
}

TEST(BuildSubmap, FiltersByConfidencePercentileAndKeepsDenseFrames) {
  const auto seq = testing::MakeBoxRoomSequence();
  Window w;
  w.frames = {0, 2, 4, 6, 8};
  w.keyframe = 2;
  SubmapOptions opt;
  opt.max_points = 1000000;
  opt.voxel_fraction = 1e-6;  // effectively no downsampling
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
