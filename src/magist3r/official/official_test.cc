// The official pipeline's registration, gates, windows, keyframes and
// references (ZoranGong/magist3r d28279d8: sim3.py, utils.py, keyframes.py,
// recon.py) on constructed inputs: each gate fails in turn, each placement is
// reached, and the estimators recover known transforms.
#include <algorithm>
#include <cmath>
#include <random>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "magist3r/official/keyframes.h"
#include "magist3r/official/pose_graph.h"
#include "magist3r/official/reconstructor.h"
#include "magist3r/official/registration.h"
#include "magist3r/util/check.h"

namespace magist3r::official {
namespace {

using ::testing::ElementsAre;
using ::testing::HasSubstr;

Sim3d KnownSim3() {
  return Sim3d(1.7, Eigen::Quaterniond(Eigen::AngleAxisd(0.6, Eigen::Vector3d(1, 2, 3).normalized())),
               Eigen::Vector3d(0.4, -1.2, 2.0));
}

double RotationErrorDeg(const Sim3d& a, const Sim3d& b) { return a.rotation.angularDistance(b.rotation) * 180 / M_PI; }

// Points of a room-sized cloud, their images under `t`, and a fraction replaced by outliers.
struct Correspondences {
  std::vector<Eigen::Vector3d> src, dst;
  std::vector<double> conf;
  std::vector<bool> outlier;
};
Correspondences Make(int n, double outlier_fraction, double noise, const Sim3d& t, uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-2, 2);
  std::normal_distribution<double> g(0, noise);
  Correspondences c;
  for (int i = 0; i < n; ++i) {
    const Eigen::Vector3d p(u(rng), u(rng), 3 + u(rng));
    const bool out = i < outlier_fraction * n;
    c.src.push_back(p);
    c.dst.push_back(out ? Eigen::Vector3d(3 * u(rng), 3 * u(rng), 3 * u(rng))
                        : Eigen::Vector3d(t * p + Eigen::Vector3d(g(rng), g(rng), g(rng))));
    c.conf.push_back(out ? 1.5 : 5.0);
    c.outlier.push_back(out);
  }
  return c;
}

TEST(WeightedUmeyama, RecoversASim3AndIgnoresZeroWeights) {
  Correspondences c = Make(200, 0.3, 0.0, KnownSim3(), 1);
  std::vector<double> w(c.conf.size());
  for (std::size_t i = 0; i < w.size(); ++i) w[i] = c.outlier[i] ? 0.0 : 2.0;
  const Sim3d est = WeightedUmeyama(c.src, c.dst, w);
  EXPECT_NEAR(est.scale, 1.7, 1e-9);
  EXPECT_LT(RotationErrorDeg(est, KnownSim3()), 1e-7);
  EXPECT_LT((est.translation - KnownSim3().translation).norm(), 1e-8);
  // With the outliers weighted in, it is pulled away.
  EXPECT_GT(std::abs(WeightedUmeyama(c.src, c.dst, std::vector<double>(w.size(), 1.0)).scale - 1.7), 0.05);
}

TEST(RansacSim3, FindsTheTransformAmongManyOutliersAndReportsItsInliers) {
  const Correspondences c = Make(3000, 0.6, 0.002, KnownSim3(), 2);
  const Sim3Estimate e = RansacSim3(c.src, c.dst, c.conf);
  ASSERT_TRUE(e.valid);
  EXPECT_NEAR(e.dst_from_src.scale, 1.7, 2e-3);
  EXPECT_LT(RotationErrorDeg(e.dst_from_src, KnownSim3()), 0.2);
  EXPECT_NEAR(e.inlier_ratio, 0.4, 0.02);
  int wrong = 0;
  for (std::size_t i = 0; i < c.src.size(); ++i) wrong += e.inliers[i] == c.outlier[i];
  EXPECT_LT(wrong, 30);
  // The threshold is 2 % of the (lower) median distance of the targets to their mean.
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const auto& p : c.dst) mean += p;
  mean /= static_cast<double>(c.dst.size());
  std::vector<double> spread;
  for (const auto& p : c.dst) spread.push_back((p - mean).norm());
  std::nth_element(spread.begin(), spread.begin() + (spread.size() - 1) / 2, spread.end());
  EXPECT_NEAR(e.threshold, 0.02 * spread[(spread.size() - 1) / 2], 1e-12);
  // The same seed gives the same result.
  EXPECT_EQ(RansacSim3(c.src, c.dst, c.conf).dst_from_src.scale, e.dst_from_src.scale);
}

TEST(RansacSim3, ScoresASubsetOfLargeInputs) {
  const Correspondences c = Make(30000, 0.3, 0.001, KnownSim3(), 3);
  RansacSim3Options o;
  o.hypotheses = 64;
  const Sim3Estimate e = RansacSim3(c.src, c.dst, c.conf, o);
  EXPECT_NEAR(e.dst_from_src.scale, 1.7, 1e-3);
  EXPECT_EQ(e.inliers.size(), 30000u);  // inliers are over all points
  EXPECT_NEAR(e.inlier_ratio, 0.7, 0.01);
}

TEST(RansacSim3, UnrelatedPointsGiveAFewInliersOnly) {
  // What MAGMA at random weights produces: points unrelated to the window's.
  std::mt19937 rng(4);
  std::normal_distribution<double> g;
  Correspondences c;
  for (int i = 0; i < 2000; ++i) {
    c.src.emplace_back(g(rng), g(rng), 3 + g(rng));
    c.dst.emplace_back(g(rng), g(rng), g(rng));
    c.conf.push_back(1.0 + std::abs(g(rng)));
  }
  const Sim3Estimate e = RansacSim3(c.src, c.dst, c.conf);
  EXPECT_LT(e.inlier_ratio, 0.05);
  EXPECT_FALSE(CheckGates(e, 1.8).passed);
}

Sim3Estimate Estimate(double scale, double ratio) {
  Sim3Estimate e;
  e.dst_from_src = KnownSim3();
  e.dst_from_src.scale = scale;
  e.inlier_ratio = ratio;
  e.valid = std::isfinite(scale) && scale > 0;
  return e;
}

TEST(Gates, EachGateFailsInTurnAndIsNamed) {
  EXPECT_TRUE(CheckGates(Estimate(1.7, 0.5), 4.0).passed);
  const GateResult nan = CheckGates(Estimate(std::nan(""), 0.5), 4.0);
  EXPECT_FALSE(nan.passed);
  EXPECT_THAT(nan.failure, HasSubstr("scale"));
  EXPECT_THAT(CheckGates(Estimate(-1.0, 0.5), 4.0).failure, HasSubstr("scale"));
  const GateResult ratio = CheckGates(Estimate(1.7, 0.24), 4.0);
  EXPECT_FALSE(ratio.passed);
  EXPECT_THAT(ratio.failure, HasSubstr("inlier ratio 0.24 < 0.25"));
  const GateResult conf = CheckGates(Estimate(1.7, 0.25), 2.99);
  EXPECT_FALSE(conf.passed);
  EXPECT_THAT(conf.failure, HasSubstr("mean inlier confidence 2.99 < 3"));
  EXPECT_TRUE(CheckGates(Estimate(1.7, 0.25), 3.0).passed);  // the bounds are inclusive
}

TEST(Placement, MagmaAnchorOrPerFrameInTheReferencesOrder) {
  AnchorEstimate same{KnownSim3(), 0.01};
  Sim3d turned = KnownSim3();
  turned.rotation = turned.rotation * Eigen::Quaterniond(Eigen::AngleAxisd(2.0 * M_PI / 180, Eigen::Vector3d::UnitZ()));
  AnchorEstimate rotated{turned, 0.01};
  Sim3d grown = KnownSim3();
  grown.scale *= 1.03;
  AnchorEstimate scaled{grown, 0.01};

  PlacementDecision d = DecidePlacement(Estimate(1.7, 0.5), 4.0, same);
  EXPECT_EQ(d.placement, Placement::kMagma);
  EXPECT_STREQ(PlacementName(d.placement), "l2w");
  d = DecidePlacement(Estimate(1.7, 0.5), 4.0, std::nullopt);
  EXPECT_EQ(d.placement, Placement::kMagma);  // no anchor: nothing to disagree with
  d = DecidePlacement(Estimate(1.7, 0.5), 4.0, rotated);
  EXPECT_EQ(d.placement, Placement::kAnchor);
  EXPECT_FALSE(d.anchor_agrees);
  EXPECT_THAT(d.reason, HasSubstr("disagree"));
  EXPECT_NEAR(d.global_from_local.rotation.angularDistance(turned.rotation), 0, 1e-12);
  EXPECT_EQ(DecidePlacement(Estimate(1.7, 0.5), 4.0, scaled).placement, Placement::kAnchor);
  d = DecidePlacement(Estimate(1.7, 0.1), 4.0, same);
  EXPECT_EQ(d.placement, Placement::kAnchor);
  EXPECT_THAT(d.reason, HasSubstr("inlier ratio"));
  d = DecidePlacement(Estimate(1.7, 0.1), 4.0, std::nullopt);
  EXPECT_EQ(d.placement, Placement::kPerFrame);
  EXPECT_STREQ(PlacementName(d.placement), "perframe");
  double rot = 0, ratio = 0;
  EXPECT_FALSE(AnchorAgrees(KnownSim3(), turned, {}, &rot, &ratio));
  EXPECT_NEAR(rot, 2.0, 1e-6);
  EXPECT_NEAR(ratio, 1.0, 1e-12);
}

TEST(Anchor, IrlsRecoversTheFrameAndNeedsEnoughConfidentPoints) {
  Correspondences c = Make(600, 0.1, 0.001, KnownSim3(), 5);
  std::vector<double> conf(600);
  for (int i = 0; i < 600; ++i) conf[i] = 1.0 + 0.01 * ((i * 7) % 600);  // distinct
  const auto a = EstimateAnchor(c.src, conf, c.dst);
  ASSERT_TRUE(a.has_value());
  EXPECT_NEAR(a->global_from_local.scale, 1.7, 5e-3);
  EXPECT_LT(RotationErrorDeg(a->global_from_local, KnownSim3()), 0.3);
  EXPECT_LT(a->rel_residual, 0.01);
  // 200 points: the top half by confidence is 100, not more than 100.
  c.src.resize(200);
  c.dst.resize(200);
  conf.resize(200);
  EXPECT_FALSE(EstimateAnchor(c.src, conf, c.dst).has_value());
}

TEST(Normalisation, TopRatioMaskAndMultiviewScaleAsTheReference) {
  std::vector<double> v = {10, 1, 2, 3, 4, 5, 6, 7, 8, 9};
  // quantile(0.1) of 1..10 = 1.9: all but the 1.
  const std::vector<bool> m = TopRatioMask(v, 0.9);
  EXPECT_EQ(std::count(m.begin(), m.end(), true), 9);
  EXPECT_FALSE(m[1]);
  const std::vector<bool> half = TopRatioMask(v, 0.5);
  EXPECT_EQ(std::count(half.begin(), half.end(), true), 5);  // quantile(0.5) = 5.5
  const std::vector<Eigen::Vector3f> a = {{3, 4, 0}, {0, 0, 100}}, b = {{0, 0, 1}};
  const std::vector<bool> va = {true, false}, vb = {true};
  EXPECT_NEAR(MultiviewScale({&a, &b}, {&va, &vb}), 3.0, 1e-7);  // (5 + 1) / 2
}

TEST(Windows, AsMakeWindows) {
  const auto w = MakeWindows(25, 10, 7);
  ASSERT_EQ(w.size(), 4u);
  EXPECT_EQ(w[0].front(), 0);
  EXPECT_EQ(w[1].front(), 7);
  EXPECT_EQ(w[2].front(), 14);
  EXPECT_EQ(w[3].front(), 15);  // moved back to end at frame 24
  EXPECT_EQ(w[3].back(), 24);
  EXPECT_EQ(MakeWindows(5, 10, 7), (std::vector<std::vector<int>>{{0, 1, 2, 3, 4}}));
  EXPECT_EQ(MakeWindows(10, 10, 7).size(), 1u);
  EXPECT_EQ(MakeWindows(17, 10, 7).size(), 2u);  // 0..9, 7..16
  EXPECT_THROW(MakeWindows(10, 10, 0), Error);
}

KeyframeEntry Entry(std::vector<float> d, double score, bool low = false, int window = 0) {
  KeyframeEntry e;
  e.descriptor = std::move(d);
  e.score = score;
  e.low_conf = low;
  e.window = window;
  e.tokens = std::make_shared<int>(static_cast<int>(score * 10));
  return e;
}

TEST(Keyframes, AHigherScoreReplacesAnEntryButKeepsItsFirstTokens) {
  KeyframeDatabase db;
  db.AddOrUpdate(4, Entry({1, 0}, 2.0));
  const void* first = db.entries().at(4).tokens.get();
  db.AddOrUpdate(4, Entry({0, 1}, 1.0));  // lower: ignored
  EXPECT_EQ(db.entries().at(4).descriptor, (std::vector<float>{1, 0}));
  db.AddOrUpdate(4, Entry({0, 1}, 2.0));  // equal: ignored
  EXPECT_EQ(db.entries().at(4).descriptor, (std::vector<float>{1, 0}));
  db.AddOrUpdate(4, Entry({0, 1}, 3.0, false, 2));
  EXPECT_EQ(db.entries().at(4).descriptor, (std::vector<float>{0, 1}));
  EXPECT_EQ(db.entries().at(4).window, 2);
  EXPECT_EQ(db.entries().at(4).tokens.get(), first);
  EXPECT_EQ(db.size(), 1u);
}

TEST(References, OrderedByConfidenceThenSimilarityWithTheFallbackPool) {
  std::map<int, KeyframeEntry> pool;
  pool[0] = Entry({1, 0}, 1);
  pool[4] = Entry({0.8f, 0.6f}, 1);
  pool[7] = Entry({1, 0}, 1, /*low=*/true);
  pool[9] = Entry({0.8f, 0.6f}, 1);
  // The window's two frames: the similarity is the best of the two.
  const std::vector<std::vector<float>> q = {{1, 0}, {0, 1}};
  Retrieval r = Retrieve(pool, q, 3);
  EXPECT_THAT(r.frames, ElementsAre(0, 4, 9));  // 7 is low-confidence: last though most similar
  EXPECT_NEAR(r.top_similarity, 1.0, 1e-7);
  EXPECT_THAT(Retrieve(pool, q, 10).frames, ElementsAre(0, 4, 9, 7));

  KeyframeDatabase db;
  db.AddOrUpdate(0, Entry({0, 1}, 1));
  std::map<int, KeyframeEntry> previous;
  previous[20] = Entry({1, 0}, 1);
  const std::vector<std::vector<float>> query = {{1, 0}};
  ReferenceOptions o;
  std::map<int, KeyframeEntry> used;
  // Window 1 bootstraps with the previous window's frames.
  EXPECT_THAT(SelectReferences(db, previous, 1, query, o, &used).frames, ElementsAre(20, 0));
  // Window 5: the database alone has similarity 0 < 0.7, so the fallback pool adds the previous window.
  r = SelectReferences(db, previous, 5, query, o, &used);
  EXPECT_THAT(r.frames, ElementsAre(20, 0));
  EXPECT_EQ(used.size(), 2u);
  // A database frame similar enough: no fallback.
  db.AddOrUpdate(3, Entry({0.9f, 0.43589f}, 1));
  r = SelectReferences(db, previous, 5, query, o, &used);
  EXPECT_THAT(r.frames, ElementsAre(3, 0));
  EXPECT_EQ(used.size(), 2u);
}

TEST(WindowPoseGraph, ALoopPullsTheDriftedChainBackAsMuchAsReconsWeightsSay) {
  // Five windows 1 m apart; the chain of anchor edges carries a drift of
  // 0.2 degrees of yaw per window (the initial nodes follow it); one loop
  // from window 4 back to window 0 measures the truth.
  const auto yaw = [](double deg) {
    return Eigen::Quaterniond(Eigen::AngleAxisd(deg * M_PI / 180, Eigen::Vector3d::UnitZ()));
  };
  std::vector<Sim3d> truth, drifted;
  for (int w = 0; w < 5; ++w) {
    truth.emplace_back(1.0, Eigen::Quaterniond::Identity(), Eigen::Vector3d(w, 0, 0));
    drifted.emplace_back(1.0, yaw(0.2 * w), Eigen::Vector3d(w, 0.005 * w * w, 0));
  }
  std::map<int, WindowEdge> anchors, loops;
  for (int w = 1; w < 5; ++w) anchors[w] = WindowEdge{w - 1, drifted[w], 0.01};
  loops[4] = WindowEdge{0, truth[4], 0.8};
  const OfficialPgoResult r = OptimizeWindows(drifted, anchors, loops);
  ASSERT_EQ(r.nodes.size(), 5u);
  EXPECT_LT((r.nodes[0].translation - drifted[0].translation).norm(), 1e-9);  // node 0 held
  // A loop weighs 2 % of an anchor (loop_rel_weight), so it moves the chain
  // only part of the way.
  const double before = (drifted[4].translation - truth[4].translation).norm();
  const double after = (r.nodes[4].translation - truth[4].translation).norm();
  // Measured: 24 % of the error of window 4 removed.
  EXPECT_LT(after, 0.9 * before) << r.report;
  EXPECT_GT(after, 0.5 * before) << r.report;
  // recon.py's weights: 1 / 0.01^2 per anchor, lam * quality for the loop.
  ASSERT_EQ(r.anchor_information.size(), 4u);
  EXPECT_NEAR(r.anchor_information[0], 1e4, 1e-6);
  ASSERT_EQ(r.loop_information.size(), 1u);
  EXPECT_NEAR(r.loop_information[0], 0.02 * 1e4 / 0.8 * 0.8, 1e-9);
  // The corrections map the initial nodes onto the optimised ones.
  const Sim3d moved = r.corrections[3] * drifted[3];
  EXPECT_LT((moved.translation - r.nodes[3].translation).norm(), 1e-9);
  // Without loops nothing moves.
  loops.clear();
  const OfficialPgoResult still = OptimizeWindows(drifted, anchors, loops);
  EXPECT_LT((still.nodes[4].translation - drifted[4].translation).norm(), 1e-6);
}

// Frames of a camera sliding sideways by `step` metres per frame in front of
// a wall 2 m away (90 degree field of view: the view is 4 m wide there), so
// that the true covisibility of frames k apart is 1 - step * k / 4.
class WallSource : public FeatureSource {
 public:
  WallSource(double step, int res) : step_(step), res_(res) {}
  std::vector<FrameFeatures> Predict(const std::vector<int>& frames) override {
    std::vector<FrameFeatures> out;
    const double f = res_ / 2.0;
    for (int frame : frames) {
      FrameFeatures ff;
      ff.frame = frame;
      ff.intrinsics << f, 0, (res_ - 1) / 2.0, 0, f, (res_ - 1) / 2.0, 0, 0, 1;
      ff.window_from_cam = Eigen::Matrix4d::Identity();
      ff.window_from_cam(0, 3) = step_ * (frame - frames[0]);  // the window frame: the first camera
      for (int y = 0; y < res_; ++y) {
        for (int x = 0; x < res_; ++x) {
          const Eigen::Vector3f cam(static_cast<float>((x - (res_ - 1) / 2.0) / f * 2.0),
                                    static_cast<float>((y - (res_ - 1) / 2.0) / f * 2.0), 2.0f);
          ff.cam_points.push_back(cam);
          ff.world_points.push_back(cam + Eigen::Vector3f(static_cast<float>(ff.window_from_cam(0, 3)), 0, 0));
          ff.depth_conf.push_back(5.0f);
        }
      }
      out.push_back(std::move(ff));
      ++predictions;
    }
    return out;
  }
  int predictions = 0;

 private:
  double step_;
  int res_;
};

TEST(FrameSelection, TheFarthestFrameThatStaysCoVisibleWithinTheGaps) {
  FrameSelectionOptions o;
  o.res = 32;
  {
    WallSource wall(0.04, o.res);  // covisibility 1 - 0.01 k: 0.90 at k = 10
    // On 32x32 pixels a shift of 0.32 k pixels loses ceil(0.32 k) of 32 columns.
    EXPECT_NEAR(Covisibility(wall, 0, {4}, o)[0], 1 - 2.0 / 32, 1e-9);
    EXPECT_NEAR(Covisibility(wall, 0, {10}, o)[0], 1 - 4.0 / 32, 1e-9);
    const std::vector<int> sel = SelectFrames(101, wall, o);
    ASSERT_GE(sel.size(), 3u);
    EXPECT_EQ(sel.front(), 0);
    EXPECT_EQ(sel.back(), 100);
    for (std::size_t i = 1; i + 1 < sel.size(); ++i) {
      EXPECT_GE(sel[i] - sel[i - 1], 9) << i;
      EXPECT_LE(sel[i] - sel[i - 1], 10) << i;
    }
  }
  {
    WallSource slow(0.005, o.res);  // always co-visible: the maximum gap, 40
    const std::vector<int> sel = SelectFrames(101, slow, o);
    EXPECT_EQ(sel, (std::vector<int>{0, 40, 80, 100}));
  }
  {
    WallSource fast(0.3, o.res);  // never 90 % co-visible: the minimum gap, 8
    int pairs = 0;
    const std::vector<int> sel = SelectFrames(30, fast, o, &pairs);
    EXPECT_EQ(sel, (std::vector<int>{0, 8, 16, 24, 29}));
    EXPECT_GT(pairs, 0);
    EXPECT_EQ(fast.predictions, 2 * pairs);  // one forward pass per pair
  }
}

}  // namespace
}  // namespace magist3r::official
