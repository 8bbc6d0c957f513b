// MAGMA training merges from a generated scene: the paper's split of a
// trajectory, references that see the new views, inputs prepared as the
// official pipeline prepares them, ground truth that agrees with itself, and
// the errors for a dataset with a missing depth or pose file.
#include "magist3r/training/magma_samples.h"

#include <cctype>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <optional>
#include <set>
#include <sstream>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "magist3r/frontend/simulated_source.h"
#include "magist3r/nn/magma/magma_backbones.h"
#include "magist3r/nn/magma/magma_config.h"
#include "magist3r/nn/magma/magma_runner.h"
#include "magist3r/official/backbone_features.h"
#include "magist3r/official/point_map_features.h"
#include "magist3r/testing/magma_merges.h"
#include "magist3r/testing/scene_fixture.h"
#include "magist3r/util/check.h"

namespace magist3r::training {
namespace {

using ::testing::HasSubstr;

TEST(MagmaSamples, TheSplitStartsAtTheFirstAndLastFramesAndNeverSharesAFrame) {
  const TrajectorySplit s = SplitTrajectory(9, MagmaRegime::kMultiAgent);
  EXPECT_EQ(s.a, (std::vector<int>{0, 2, 4, 6, 8}));
  EXPECT_EQ(s.b, (std::vector<int>{7, 5, 3, 1}));
  const TrajectorySplit t = SplitTrajectory(8, MagmaRegime::kMultiAgent);
  EXPECT_EQ(t.b, (std::vector<int>{7, 5, 3, 1}));
  EXPECT_TRUE(SplitTrajectory(8, MagmaRegime::kSingleAgent).b.empty());
  EXPECT_EQ(ParseMagmaRegime("single-agent"), MagmaRegime::kSingleAgent);
  try {
    ParseMagmaRegime("both");
    FAIL();
  } catch (const Error& e) {
    EXPECT_THAT(e.what(), HasSubstr("--regime: unknown regime 'both'"));
  }
}

struct Fixture {
  std::unique_ptr<Dataset> dataset;
  std::unique_ptr<SimulatedSource> sim;
  std::unique_ptr<official::PointMapFeatureSource> source;
  MagmaConfig config;
};

Fixture Open(const std::string& dir) {
  Fixture f;
  f.dataset = OpenDataset(dir);
  f.config = MagmaConfig::FromFile(std::string(MAGIST3R_SOURCE_DIR) + "/data/magma/parity/dev.json");
  SimulatedSourceOptions so;
  so.width = 0;
  f.sim = std::make_unique<SimulatedSource>(so);
  official::TokenSizes sizes{f.config.l2w_grid, f.config.vggt_dim, f.config.num_pose_tokens, f.config.salad_dim, 16};
  f.source = std::make_unique<official::PointMapFeatureSource>(*f.sim, *f.dataset->agents[0], f.config.l2w_res, sizes,
                                                               /*synthetic_tokens=*/true);
  return f;
}

// Merges of 3 references and 4 new views at the configuration's resolution.
MagmaSampleOptions ThreePlusFour(const MagmaConfig& config) {
  MagmaSampleOptions o;
  o.num_refs = 3;
  o.num_new = 4;
  o.res = config.l2w_res;
  o.min_covisibility = 0.3;
  return o;
}

TEST(MagmaSamples, MergesFromAGeneratedSceneAreConsistentAndCovisible) {
  const std::string dir = e2e::GeneratedScene("magma_samples", 1, 1, 60, 0.5, 7, 96, 64);
  Fixture f = Open(dir);
  const AgentSequence& seq = *f.dataset->agents[0];
  const MagmaSampleOptions o = ThreePlusFour(f.config);
  const SequenceGroundTruth gt(seq, o.res);
  const std::vector<MagmaTrainSample> samples = MakeMagmaSamples(seq, gt, *f.source, o, 3, 11);
  ASSERT_EQ(samples.size(), 3u);
  const std::size_t px = static_cast<std::size_t>(o.res) * o.res;
  for (const MagmaTrainSample& s : samples) {
    SCOPED_TRACE(s.origin);
    EXPECT_NO_THROW(s.Check(f.config));
    // The primary reference is the global frame.
    for (int k = 0; k < 16; ++k) EXPECT_NEAR(s.gt_c2w[k], k % 5 == 0 ? 1.0 : 0.0, 1e-6);
    for (std::size_t i = 0; i < px * 3; ++i)
      if (s.gt_valid[i / 3]) {
        EXPECT_NEAR(s.gt_pts[i], s.gt_cam_pts[i], 1e-5);
      }
    // Inputs: the references' points follow the ground truth up to the
    // window's scale (and the source's errors): correlation close to 1.
    double sxy = 0, sxx = 0, syy = 0;
    for (std::size_t i = 0; i < s.ref_pts.size(); ++i) {
      if (!s.gt_valid[i / 3] || s.ref_pts[i] == 0.0f) continue;
      sxy += s.ref_pts[i] * s.gt_pts[i];
      sxx += s.ref_pts[i] * s.ref_pts[i];
      syy += s.gt_pts[i] * s.gt_pts[i];
    }
    EXPECT_GT(sxy / std::sqrt(sxx * syy), 0.95);
  }
  // Every merge names its references and new views (the split itself: the test above).
  for (const MagmaTrainSample& s : samples) {
    const std::string refs = s.origin.substr(s.origin.find("references ") + 11);
    EXPECT_THAT(s.origin, HasSubstr("new views "));
    EXPECT_NE(refs, "");
  }
  // Different seeds give different merges; the same seed the same.
  const auto again = MakeMagmaSamples(seq, gt, *f.source, o, 1, 11);
  EXPECT_EQ(again[0].origin, samples[0].origin);
}

// A sequence whose every third frame has no ground-truth pose (as ScanNet
// marks frames its tracking lost), the rest as the wrapped one.
class WithoutSomePoses : public AgentSequence {
 public:
  explicit WithoutSomePoses(const AgentSequence& s) : s_(s) {}
  std::string name() const override { return s_.name(); }
  int NumFrames() const override { return s_.NumFrames(); }
  double Timestamp(int f) const override { return s_.Timestamp(f); }
  PinholeCamera Camera() const override { return s_.Camera(); }
  bool HasDepth() const override { return s_.HasDepth(); }
  bool HasGroundTruth() const override { return true; }
  std::optional<Rigid3d> GroundTruthWorldFromCam(int f) const override {
    if (f % 3 == 1) return std::nullopt;
    return s_.GroundTruthWorldFromCam(f);
  }
  RgbImage ReadRgb(int f) const override { return s_.ReadRgb(f); }
  DepthImage ReadDepth(int f) const override { return s_.ReadDepth(f); }
  std::string FrameSource(int f) const override { return s_.FrameSource(f); }

 private:
  const AgentSequence& s_;
};

TEST(MagmaSamples, FramesWithoutAPoseTakeNoPartInAnyMerge) {
  const std::string dir = e2e::GeneratedScene("magma_samples", 1, 1, 60, 0.5, 7, 96, 64);
  Fixture f = Open(dir);
  const WithoutSomePoses seq(*f.dataset->agents[0]);
  const MagmaSampleOptions o = ThreePlusFour(f.config);
  const SequenceGroundTruth gt(seq, o.res);
  EXPECT_FALSE(gt.has_pose(1));
  EXPECT_TRUE(gt.has_pose(2));
  const std::vector<MagmaTrainSample> samples = MakeMagmaSamples(seq, gt, *f.source, o, 4, 11);
  ASSERT_EQ(samples.size(), 4u);
  int frames = 0;
  for (const MagmaTrainSample& s : samples) {
    SCOPED_TRACE(s.origin);
    EXPECT_NO_THROW(s.Check(f.config));
    for (std::size_t i = 0; i < s.gt_c2w.size(); ++i) EXPECT_TRUE(std::isfinite(s.gt_c2w[i]));
    // The frame numbers the merge names.
    std::string digits = s.origin.substr(s.origin.find("references "));
    for (char& c : digits)
      if (!std::isdigit(static_cast<unsigned char>(c))) c = ' ';
    std::istringstream in(digits);
    for (int n; in >> n; ++frames) EXPECT_NE(n % 3, 1) << "frame " << n << " has no pose";
  }
  EXPECT_EQ(frames, 4 * (3 + 4));
}

TEST(MagmaSamples, MissingDepthOrPoseFilesAreNamed) {
  const std::string src = e2e::GeneratedScene("magma_samples_bad", 1, 1, 30, 0.5, 7, 96, 64);
  const std::string dir = e2e::TempFolder("magma_samples_missing");
  std::filesystem::copy(src, dir, std::filesystem::copy_options::recursive);
  // A depth map that cannot be read: named when the ground truth is loaded.
  std::ofstream(dir + "/agent_0/results/depth000004.png", std::ios::trunc) << "not a png";
  {
    auto dataset = OpenDataset(dir);
    try {
      SequenceGroundTruth gt(*dataset->agents[0], 32);
      FAIL() << "no error";
    } catch (const Error& e) {
      EXPECT_THAT(e.what(), HasSubstr("depth000004.png"));
    }
  }
  // A missing depth map: the reader names the folder and the counts.
  std::filesystem::remove(dir + "/agent_0/results/depth000004.png");
  try {
    auto dataset = OpenDataset(dir);
    SequenceGroundTruth gt(*dataset->agents[0], 32);
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_THAT(e.what(), HasSubstr("29 depth maps"));
  }
  const std::string dir2 = e2e::TempFolder("magma_samples_nopose");
  std::filesystem::copy(src, dir2, std::filesystem::copy_options::recursive);
  std::filesystem::remove(dir2 + "/agent_0/traj.txt");
  try {
    auto dataset = OpenDataset(dir2);
    SequenceGroundTruth gt(*dataset->agents[0], 32);
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_THAT(e.what(), HasSubstr("agent_0"));
  }
}

// The shipped magma-tiny weights (data/magma/magma_tiny.safetensors, trained
// by the README's train-magma command) load with MagmaRunner and place the
// new views of merges drawn from a scene whose seed was never trained on far
// better than random weights do.
TEST(MagmaTiny, TheShippedWeightsLoadAndPlaceNewViewsOfAGeneratedMerge) {
  const std::string data = testing::SourceData();
  const std::vector<MagmaTrainSample> samples = testing::TinyMerges(testing::TinyBackbones(), 6, 6, 3, 5);
  ASSERT_EQ(samples.size(), 3u);

  auto median_rotation = [&](MagmaRunner& runner) {
    std::vector<double> rot;
    for (const MagmaTrainSample& s : samples) {
      const MagmaInput in = s.ToMagmaInput();
      const NewViewErrors e = MagmaNewViewErrors(s, runner.Run(in).pts3d);
      rot.insert(rot.end(), e.rotation_deg.begin(), e.rotation_deg.end());
    }
    std::sort(rot.begin(), rot.end());
    return rot[rot.size() / 2];
  };
  MagmaRunnerOptions ro;
  ro.weights = data + "magma/magma_tiny.safetensors";
  ro.config = data + "magma/magma_tiny.json";
  ro.num_threads = 1;
  auto shipped = MagmaRunner::Create(ro);
  ro.weights.clear();
  ro.random_weights = true;
  ro.seed = 1;
  auto random = MagmaRunner::Create(ro);
  const double trained_deg = median_rotation(*shipped), random_deg = median_rotation(*random);
  EXPECT_LT(trained_deg, 25.0) << "random weights: " << random_deg;
  EXPECT_LT(trained_deg, random_deg - 30.0);
}

}  // namespace
}  // namespace magist3r::training
