#include <cmath>
#include <limits>

#include <gtest/gtest.h>

#include "magist3r/util/check.h"

#include "magist3r/frontend/simulated_source.h"
#include "magist3r/testing/testing_scene.h"
#include "magist3r/geometry/umeyama.h"
#include "magist3r/map/agent_pipeline.h"

namespace magist3r {
namespace {

// Camera-centre RMSE after a Sim(3) alignment to the ground truth, and the
// length of the ground-truth path (both metres).
std::pair<double, double> AteSim3(const AgentSequence& seq, const AgentMap& map, int segment) {
  const Trajectory t = map.SegmentTrajectory(segment);
  const std::vector<int> frames = map.SegmentFrames(segment);
  std::vector<Eigen::Vector3d> est, gt;
  for (std::size_t i = 0; i < t.size(); ++i) {
    est.push_back(t[i].world_from_cam.translation);
    gt.push_back(seq.GroundTruthWorldFromCam(frames[i])->translation);
  }
  const Sim3Alignment a = EstimateSim3(est, gt);
  EXPECT_TRUE(a.success);
  double length = 0;
  for (std::size_t i = 1; i < gt.size(); ++i) length += (gt[i] - gt[i - 1]).norm();
  return {a.rms_residual, length};
}

AgentPipelineOptions SmallOptions() {
  AgentPipelineOptions o;
  o.window.frame_stride = 2;
  o.window.window_size = 5;
  o.window.overlap = 1;
  o.progress = false;
  return o;
}

TEST(AgentPipeline, ReconstructsTheBoxRoomTrajectory) {
  const auto seq = testing::MakeBoxRoomSequence();
  SimulatedSourceOptions so;
  so.width = 64;
  SimulatedSource source(so);
  AgentPipeline pipeline(*seq, source, SmallOptions());
  pipeline.Run();
  const AgentMap& map = pipeline.map();
  EXPECT_EQ(map.NumSegments(), 1);
  EXPECT_EQ(pipeline.stats().failed_merges, 0);
  EXPECT_EQ(map.SegmentFrames(0).size(), 30u);  // frames 0, 2, ..., 58
  const auto [ate, length] = AteSim3(*seq, map, 0);
  // The simulated source errs by ~1 % in depth and pose per window; chained
  // over 15 windows the drift stays within a few percent of the path length.
  EXPECT_LT(ate, 0.03 * length) << "ATE " << ate << " m over " << length << " m";
  EXPECT_GT(map.SegmentCloud(0, 0.0).size(), 1000u);
  EXPECT_GT(pipeline.stats().max_submap_bytes, 0u);
}

TEST(AgentPipeline, CorruptFramesAreSkippedAndCounted) {
  testing::BoxRoomOptions ro;
  ro.corrupt_frames = {6};  // inside a window, not a shared frame
  const auto seq = testing::MakeBoxRoomSequence(ro);
  SimulatedSourceOptions so;
  so.width = 64;
  SimulatedSource source(so);
  AgentPipeline pipeline(*seq, source, SmallOptions());
  pipeline.Run();
  EXPECT_EQ(pipeline.stats().frames_skipped, 1);
  EXPECT_EQ(pipeline.map().NumSegments(), 1);
  const auto frames = pipeline.map().SegmentFrames(0);
  EXPECT_EQ(std::count(frames.begin(), frames.end(), 6), 0);
  EXPECT_EQ(frames.size(), 29u);
}

TEST(AgentPipeline, ABrokenMergeStartsANewSegment) {
  testing::BoxRoomOptions ro;
  ro.corrupt_frames = {8};  // the frame windows 0 and 1 share
  const auto seq = testing::MakeBoxRoomSequence(ro);
  SimulatedSourceOptions so;
  so.width = 64;
  SimulatedSource source(so);
  AgentPipeline pipeline(*seq, source, SmallOptions());
  pipeline.Run();
  EXPECT_EQ(pipeline.stats().failed_merges, 1);
  EXPECT_EQ(pipeline.map().NumSegments(), 2);
  EXPECT_EQ(pipeline.map().Segment(0), 0);
  EXPECT_EQ(pipeline.map().Segment(1), 1);
  EXPECT_FALSE(pipeline.stats().warnings.empty());
}

TEST(AgentPipeline, UnknownAlignerIsAnError) {
  AgentPipelineOptions o = SmallOptions();
  o.aligner_name = "nope";
  const auto seq = testing::MakeBoxRoomSequence();
  SimulatedSource source(SimulatedSourceOptions{});
  EXPECT_THROW(AgentPipeline(*seq, source, o), Error);
}

}  // namespace
}  // namespace magist3r

namespace magist3r {
namespace {

// A source that breaks: the simulated source with NaN and infinite values
// written into every prediction (as a misbehaving network would).
class NonFiniteSource : public PointMapSource {
 public:
  std::string name() const override { return "non-finite"; }
  bool NeedsDepth() const override { return true; }
  WindowPrediction Predict(const WindowInput& input) override {
    WindowPrediction p = inner_.Predict(input);
    for (FramePrediction& f : p.frames) {
      f.depth.data[0] = std::numeric_limits<float>::quiet_NaN();
      f.confidence.data[1] = std::numeric_limits<float>::infinity();
      f.point_map[2] = Eigen::Vector3f::Constant(std::numeric_limits<float>::infinity());
    }
    return p;
  }

 private:
  SimulatedSource inner_{[] {
    SimulatedSourceOptions o;
    o.width = 64;
    return o;
  }()};
};

TEST(AgentPipeline, NonFiniteValuesAreSkippedAndWarnedOnce) {
  const auto seq = testing::MakeBoxRoomSequence();
  NonFiniteSource source;
  AgentPipeline pipeline(*seq, source, SmallOptions());
  pipeline.Run();
  const AgentRunStats& s = pipeline.stats();
  // Three bad pixels per frame, every frame of every window.
  int frames = 0;
  for (int i = 0; i < pipeline.map().NumSubmaps(); ++i)
    frames += static_cast<int>(pipeline.map().submap(i).frames.size());
  EXPECT_EQ(s.non_finite_pixels, 3 * frames);
  int warnings = 0;
  for (const std::string& w : s.warnings) warnings += w.find("non-finite") != std::string::npos;
  EXPECT_EQ(warnings, 1);
  EXPECT_EQ(pipeline.map().NumSegments(), 1);
  for (int i = 0; i < pipeline.map().NumSubmaps(); ++i)
    for (const auto& p : pipeline.map().submap(i).points.points) ASSERT_TRUE(p.allFinite());
}

}  // namespace
}  // namespace magist3r
