#include <cmath>
#include <cstdio>

#include <Eigen/Eigenvalues>
#include <gtest/gtest.h>

#include "magist3r/testing/testing_scene.h"
#include "magist3r/geometry/lie.h"
#include "magist3r/loop/loop_detector.h"
#include "magist3r/eval/loop_evaluation.h"
#include "magist3r/loop/loop_verification.h"
#include "magist3r/testing/testing_rooms.h"
#include "magist3r/util/check.h"

// These tests check the mechanics under the `mild` error model of the simulated
// source (no drifting biases), against bounds derived for it; the default
// `vggt-like` model is exercised end to end in tests/e2e.
namespace magist3r {
namespace {

constexpr char kVocabulary[] = MAGIST3R_SOURCE_DIR "/data/orb_vocabulary.bin";

WindowOptions Windows() {
  WindowOptions wo;
  wo.frame_stride = 5;
  wo.window_size = 3;
  wo.overlap = 1;
  return wo;
}

SimulatedSourceOptions Source(std::uint64_t seed) {
  SimulatedSourceOptions so = SimulatedSourceOptions::Preset("mild");
  so.width = 0;  // native 320 x 240
  so.seed = seed;
  return so;
}

// Two agents in the frontend's box room on concentric circles (radius 0.6 and
// 0.45): at the same frame index they stand 15 cm apart and look the same way.
struct TwoAgents {
  std::unique_ptr<AgentSequence> seq_a, seq_b;
  std::vector<Submap> a, b;
};

const TwoAgents& BoxRoomAgents() {
  static const TwoAgents* agents = [] {
    auto* t = new TwoAgents;
    testing::BoxRoomOptions bo;
    bo.width = 320;
    bo.height = 240;
    bo.name = "agent_0";
    t->seq_a = testing::MakeBoxRoomSequence(bo);
    bo.radius = 0.45;
    bo.name = "agent_1";
    t->seq_b = testing::MakeBoxRoomSequence(bo);
    t->a = testing::BuildSimulatedSubmaps(*t->seq_a, Windows(), Source(1));
    t->b = testing::BuildSimulatedSubmaps(*t->seq_b, Windows(), Source(2));
    return t;
  }();
  return *agents;
}

Sim3d TrueQueryFromCandidate(const Submap& q, const AgentSequence& qs, const Submap& c, const AgentSequence& cs) {
  return testing::TrueWorldFromSubmap(q, qs).Inverse() * testing::TrueWorldFromSubmap(c, cs);
}

TEST(VerifyLoop, SamePlaceFromNearbyViewpointsGivesTheTrueSim3) {
  const TwoAgents& t = BoxRoomAgents();
  ASSERT_GE(t.a.size(), 5u);
  for (int k : {1, 2, 3}) {
    const KeyframeFeatures q = ExtractKeyframeFeatures(t.b[k], OrbOptions());
    const KeyframeFeatures c = ExtractKeyframeFeatures(t.a[k], OrbOptions());
    const LoopVerification r = VerifyLoop(q, c, LoopVerificationOptions());
    ASSERT_TRUE(r.verified) << "submap " << k << ": " << r.failure;
    const Sim3d truth = TrueQueryFromCandidate(t.b[k], *t.seq_b, t.a[k], *t.seq_a);
    const Sim3d& est = r.query_submap_from_candidate_submap;
    // The simulated source errs by a 2 % focal error per window, depth
    // distortion up to 3 % and pose noise, so the truth is known to a few %.
    EXPECT_NEAR(est.scale / truth.scale, 1.0, 0.05) << k;
    EXPECT_LT(RotationAngle(est.rotation, truth.rotation), 2.0 * M_PI / 180) << k;
    // (Bounds re-measured under the cue-driven mild model: translation error
    // up to 5.6 % and inlier ratios down to 0.39 on these seeds.)
    EXPECT_LT((est.translation - truth.translation).norm() / q.median_depth, 0.07) << k;
    EXPECT_GE(r.num_inliers, 25);
    EXPECT_GT(r.inlier_ratio, 0.3);
    EXPECT_GT(r.depth_consistency, 0.9);
    const Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, 7, 7>> eig(r.information);
    EXPECT_GT(eig.eigenvalues().minCoeff(), 0);
  }
}

TEST(VerifyLoop, ExactWithANoiseFreeSource) {
  const TwoAgents& t = BoxRoomAgents();
  SimulatedSourceOptions so = Source(5);
  so.scale_log_sigma = 0.3;  // unknown scale, nothing else
  so.depth_sigma = so.distortion_amplitude = so.outlier_fraction = 0;
  so.rotation_sigma_deg = so.translation_sigma_rel = so.focal_sigma = 0;
  const auto a = testing::BuildSimulatedSubmaps(*t.seq_a, Windows(), so, 0, 3);
  const auto b = testing::BuildSimulatedSubmaps(*t.seq_b, Windows(), so, 0, 3);
  const KeyframeFeatures q = ExtractKeyframeFeatures(b[2], OrbOptions());
  const LoopVerification r = VerifyLoop(q, ExtractKeyframeFeatures(a[2], OrbOptions()), LoopVerificationOptions());
  ASSERT_TRUE(r.verified) << r.failure;
  const Sim3d truth = TrueQueryFromCandidate(b[2], *t.seq_b, a[2], *t.seq_a);
  const Sim3d& est = r.query_submap_from_candidate_submap;
  EXPECT_NEAR(est.scale / truth.scale, 1.0, 0.005);
  EXPECT_LT(RotationAngle(est.rotation, truth.rotation), 0.3 * M_PI / 180);
  EXPECT_LT((est.translation - truth.translation).norm() / q.median_depth, 0.005);
  EXPECT_LT(r.relative_rms, 0.02);  // keypoints are rounded to pixels
}

// A strict ratio test keeps only a few of the true matches (as wide
// baselines and small images do): RANSAC's model has too few inliers.
// Matching again near that model finds the rest, and the Sim(3) is the true
// one; for keyframes of different places it finds nothing that verifies.
TEST(VerifyLoop, GuidedMatchingRecoversAModelWithTooFewInliers) {
  const TwoAgents& t = BoxRoomAgents();
  LoopVerificationOptions strict;
  strict.max_hamming_distance = 8;
  strict.guided_min_inliers = 0;
  LoopVerificationOptions guided = strict;
  guided.guided_min_inliers = 5;
  int recovered = 0;
  for (int k : {1, 2, 3}) {
    const KeyframeFeatures q = ExtractKeyframeFeatures(t.b[k], OrbOptions());
    const KeyframeFeatures c = ExtractKeyframeFeatures(t.a[k], OrbOptions());
    const LoopVerification plain = VerifyLoop(q, c, strict);
    const LoopVerification r = VerifyLoop(q, c, guided);
    std::printf("submap %d: strict %d of %d inliers (%s); guided %d of %d\n", k, plain.num_inliers,
                plain.num_lifted, plain.failure.c_str(), r.num_inliers, r.num_guided);
    if (plain.verified) continue;
    EXPECT_NE(plain.failure.find("too few"), std::string::npos) << plain.failure;
    ASSERT_TRUE(r.verified) << "submap " << k << ": " << r.failure;
    EXPECT_GT(r.num_guided, plain.num_lifted);
    EXPECT_GE(r.num_inliers, guided.min_inliers);
    const Sim3d truth = TrueQueryFromCandidate(t.b[k], *t.seq_b, t.a[k], *t.seq_a);
    const Sim3d& est = r.query_submap_from_candidate_submap;
    EXPECT_NEAR(est.scale / truth.scale, 1.0, 0.05) << k;
    EXPECT_LT(RotationAngle(est.rotation, truth.rotation), 2.0 * M_PI / 180) << k;
    EXPECT_LT((est.translation - truth.translation).norm() / q.median_depth, 0.07) << k;
    ++recovered;
  }
  EXPECT_GE(recovered, 1) << "the strict ratio test left no pair to recover: the test checks nothing";
  const LoopVerification apart =
      VerifyLoop(ExtractKeyframeFeatures(t.b[0], OrbOptions()), ExtractKeyframeFeatures(t.a[4], OrbOptions()), guided);
  EXPECT_FALSE(apart.verified);
}

TEST(VerifyLoopNear, APriorFindsTheMatchesTheRatioTestDropsAndAFarOneNone) {
  const TwoAgents& t = BoxRoomAgents();
  LoopVerificationOptions o;
  o.max_hamming_distance = 8;  // the ratio test keeps (almost) nothing
  LoopVerificationOptions plain_options = o;
  plain_options.guided_min_inliers = 0;  // and nothing recovers it
  int checked = 0;
  for (int k : {1, 2, 3}) {
    const KeyframeFeatures q = ExtractKeyframeFeatures(t.b[k], OrbOptions());
    const KeyframeFeatures c = ExtractKeyframeFeatures(t.a[k], OrbOptions());
    const LoopVerification plain = VerifyLoop(q, c, plain_options);
    if (plain.verified) continue;
    const Sim3d truth = TrueQueryFromCandidate(t.b[k], *t.seq_b, t.a[k], *t.seq_a);
    // The prior is 4 degrees and 10 % of the depth off, as a waiting loop's
    // hypothesis may be a few metres from the loop.
    const Sim3d off(1.0, Eigen::Quaterniond(Eigen::AngleAxisd(4 * M_PI / 180, Eigen::Vector3d::UnitY())),
                    Eigen::Vector3d(0.1 * q.median_depth, 0, 0));
    const LoopVerification r = VerifyLoopNear(q, c, off * truth, 0.3, o);
    ASSERT_TRUE(r.verified) << "submap " << k << ": " << r.failure << " (ratio test: " << plain.failure << ")";
    EXPECT_TRUE(r.from_prior);
    EXPECT_GE(r.num_inliers, o.min_inliers);
    const Sim3d& est = r.query_submap_from_candidate_submap;
    // The estimate is the matches', not the prior's.
    EXPECT_LT(RotationAngle(est.rotation, truth.rotation), 2.0 * M_PI / 180) << k;
    EXPECT_LT((est.translation - truth.translation).norm() / q.median_depth, 0.07) << k;
    // A prior a depth away finds no matches near it.
    const Sim3d far(1.0, Eigen::Quaterniond::Identity(), Eigen::Vector3d(q.median_depth, 0, 0));
    const LoopVerification f = VerifyLoopNear(q, c, far * truth, 0.3, o);
    EXPECT_FALSE(f.verified) << k;
    ++checked;
  }
  EXPECT_GE(checked, 1) << "the ratio test verified every pair: the test checks nothing";
  EXPECT_THROW(VerifyLoopNear(ExtractKeyframeFeatures(t.b[1], OrbOptions()), ExtractKeyframeFeatures(t.a[1], OrbOptions()),
                              Sim3d(), 1.5, o),
               Error);
}

TEST(VerifyLoop, DifferentPlacesAreNotVerified) {
  const TwoAgents& t = BoxRoomAgents();
  // Keyframes 40 frames apart look at walls about 115 degrees apart.
  const KeyframeFeatures q = ExtractKeyframeFeatures(t.b[0], OrbOptions());
  const KeyframeFeatures c = ExtractKeyframeFeatures(t.a[4], OrbOptions());
  const LoopVerification r = VerifyLoop(q, c, LoopVerificationOptions());
  EXPECT_FALSE(r.verified);
  EXPECT_FALSE(r.failure.empty());
}

// Two agents in the box room as above, walking 90 frames (three windows of 7
// frames 5 apart): a submap's keyframe and its ends are 15 frames (about 43
// degrees of the walk) apart. agent_1's submap 0 ends where agent_0's submap
// 1 begins (frame 30, 15 cm apart, looking the same way), while their
// keyframes (frames 15 and 45) look about 86 degrees apart.
struct EndsAgents {
  std::unique_ptr<AgentSequence> seq_a, seq_b;
  std::vector<Submap> a, b;
};

const EndsAgents& BoxRoomAgentsWithEnds() {
  static const EndsAgents* agents = [] {
    auto* e = new EndsAgents;
    testing::BoxRoomOptions bo;
    bo.width = 320;
    bo.height = 240;
    bo.num_frames = 91;
    bo.arc = 4.5;
    bo.name = "agent_0";
    e->seq_a = testing::MakeBoxRoomSequence(bo);
    bo.radius = 0.45;
    bo.name = "agent_1";
    e->seq_b = testing::MakeBoxRoomSequence(bo);
    WindowOptions wo = Windows();
    wo.window_size = 7;
    e->a = testing::BuildSimulatedSubmaps(*e->seq_a, wo, Source(1), 0, -1, true);
    e->b = testing::BuildSimulatedSubmaps(*e->seq_b, wo, Source(2), 0, -1, true);
    return e;
  }();
  return *agents;
}

TEST(VerifyLoop, OtherViewsOfTheSubmapsVerifyWhereTheKeyframesDoNot) {
  const EndsAgents& e = BoxRoomAgentsWithEnds();
  ASSERT_GE(e.a.size(), 3u);
  OrbOptions one, three;
  three.views = 3;
  const Submap& qs = e.b[0];
  const Submap& cs = e.a[1];
  ASSERT_EQ(qs.frames.back().frame, 30);
  ASSERT_EQ(cs.frames.front().frame, 30);
  const KeyframeFeatures q1 = ExtractKeyframeFeatures(qs, one), c1 = ExtractKeyframeFeatures(cs, one);
  EXPECT_EQ(q1.NumViews(), 1);
  const LoopVerification keyframes = VerifyLoop(q1, c1, LoopVerificationOptions());
  ASSERT_FALSE(keyframes.verified) << "the keyframes verify: the test checks nothing";
  EXPECT_EQ(keyframes.view_pairs_tried, 1);

  const KeyframeFeatures q3 = ExtractKeyframeFeatures(qs, three), c3 = ExtractKeyframeFeatures(cs, three);
  ASSERT_EQ(q3.NumViews(), 3);
  ASSERT_EQ(c3.NumViews(), 3);
  // The ends, farthest from the keyframe first (ties: the earlier frame).
  EXPECT_TRUE(q3.View(1).submap_from_cam.translation.isApprox(qs.frames.front().submap_from_cam.translation));
  EXPECT_TRUE(q3.View(2).submap_from_cam.translation.isApprox(qs.frames.back().submap_from_cam.translation));
  const LoopVerification r = VerifyLoop(q3, c3, LoopVerificationOptions());
  ASSERT_TRUE(r.verified) << r.failure;
  EXPECT_EQ(r.view_pairs_tried, 9);
  // The views that share frame 30.
  EXPECT_EQ(r.query_view, 2);
  EXPECT_EQ(r.candidate_view, 1);
  EXPECT_GE(r.view_pairs_checked, 1) << "no other pair of views overlapped: the all-pairs check checked nothing";
  const Sim3d truth = TrueQueryFromCandidate(qs, *e.seq_b, cs, *e.seq_a);
  const Sim3d& est = r.query_submap_from_candidate_submap;
  EXPECT_NEAR(est.scale / truth.scale, 1.0, 0.05);
  EXPECT_LT(RotationAngle(est.rotation, truth.rotation), 2.0 * M_PI / 180);
  EXPECT_LT((est.translation - truth.translation).norm() / q3.median_depth, 0.07);

  // Submaps that saw different walls (frames 0-30 and 60-90) verify on no
  // pair of views.
  const LoopVerification apart = VerifyLoop(q3, ExtractKeyframeFeatures(e.a[2], three), LoopVerificationOptions());
  EXPECT_FALSE(apart.verified);
  EXPECT_NE(apart.failure.find("no other of 8 view pairs"), std::string::npos) << apart.failure;
}

// The estimate of the winning pair must agree with the other pairs of views
// that overlap: a candidate whose other views saw different depths there
// (as a look-alike place would) is refused.
TEST(VerifyLoop, TheWinningViewsEstimateMustAgreeWithTheOtherOverlappingPairs) {
  const EndsAgents& e = BoxRoomAgentsWithEnds();
  OrbOptions three;
  three.views = 3;
  const KeyframeFeatures q = ExtractKeyframeFeatures(e.b[0], three);
  KeyframeFeatures c = ExtractKeyframeFeatures(e.a[1], three);
  const LoopVerification honest = VerifyLoop(q, c, LoopVerificationOptions());
  ASSERT_TRUE(honest.verified) << honest.failure;
  for (int i = 0; i < c.NumViews(); ++i) {
    if (i == honest.candidate_view) continue;
    // Stripes nearer and farther: each view then contradicts the query's
    // surfaces both ways (a uniform scale would only occlude one way).
    KeyframeFeatures& v = i == 0 ? c : c.other_views[i - 1];
    for (int y = 0; y < v.coarse_depth.height; ++y)
      for (int x = 0; x < v.coarse_depth.width; ++x) v.coarse_depth.at(x, y) *= (x / 4) % 2 ? 1.4f : 0.7f;
  }
  const LoopVerification r = VerifyLoop(q, c, LoopVerificationOptions());
  EXPECT_FALSE(r.verified);
  EXPECT_NE(r.failure.find("contradict the estimate"), std::string::npos) << r.failure;
  EXPECT_GE(r.view_pairs_checked, 1);
  LoopVerificationOptions winner_only;
  winner_only.check_all_view_pairs = false;
  const LoopVerification w = VerifyLoop(q, c, winner_only);
  EXPECT_TRUE(w.verified) << w.failure;
  EXPECT_EQ(w.view_pairs_checked, 0);
}

TEST(LoopDetector, RetrievesAndVerifiesTheOtherAgentsSubmaps) {
  const TwoAgents& t = BoxRoomAgents();
  LoopDetectorOptions o;
  o.descriptor.vocabulary = kVocabulary;
  LoopDetector detector(o);
  std::vector<LoopPair> verified;
  std::vector<LoopGroundTruthKeyframe> gt;
  int candidates = 0;
  for (const auto* subs : {&t.a, &t.b})
    for (const Submap& s : *subs) {
      gt.push_back(testing::GroundTruthKeyframe(s, s.agent == "agent_0" ? *t.seq_a : *t.seq_b));
      for (const DetectedLoop& l : detector.Process(s)) {
        ++candidates;
        if (l.verification.verified)
          verified.push_back({l.query_agent, l.query_submap, l.candidate_agent, l.candidate_submap});
      }
    }
  LoopEvaluationOptions eo;
  eo.temporal_exclusion = o.database.temporal_exclusion;
  const LoopEvaluation e = EvaluateLoops(gt, verified, eo);
  std::printf("box room, 2 agents: %d candidates over tau; %s\n", candidates, e.Summary().c_str());
  EXPECT_GT(e.true_loops, 3);
  EXPECT_EQ(e.false_positives, 0);
  EXPECT_GE(e.recall, 0.5);
  // Agent 1's submaps k >= 1 find agent 0's submap k.
  int found = 0;
  for (std::size_t k = 1; k < t.b.size(); ++k)
    for (const auto& p : verified)
      found += p.agent_a == "agent_1" && p.submap_a == static_cast<int>(k) && p.submap_b == static_cast<int>(k);
  EXPECT_GE(found, static_cast<int>(t.b.size()) - 2);
}

// Two rooms with identical walls (textures in the room's own frame) and the
// same two pieces of furniture, placed differently: look-alike places.
testing::RoomScene LookAlikeRoom(bool rearranged) {
  testing::RoomScene s;
  const Eigen::Vector3d shift = rearranged ? Eigen::Vector3d(10, 0, 0) : Eigen::Vector3d::Zero();
  s.bounds = {Eigen::Vector3d(-2.5, -1.3, -2.0) + shift, Eigen::Vector3d(2.5, 1.2, 2.0) + shift, 0};
  const Eigen::Vector3d size1(1.4, 1.1, 0.9), size2(0.8, 1.9, 0.7);  // a sofa, a wardrobe
  const Eigen::Vector3d p1 = rearranged ? Eigen::Vector3d(-2.1, 0.1, 0.7) : Eigen::Vector3d(0.4, 0.1, 0.9);
  const Eigen::Vector3d p2 = rearranged ? Eigen::Vector3d(1.2, -0.7, -1.7) : Eigen::Vector3d(-1.7, -0.7, -1.1);
  s.obstacles.push_back({p1 + shift, p1 + size1 + shift, 1});
  s.obstacles.push_back({p2 + shift, p2 + size2 + shift, 2});
  return s;
}

struct RoomAgent {
  std::unique_ptr<AgentSequence> seq;
  std::vector<Submap> submaps;
};

RoomAgent MakeRoomAgent(bool rearranged, double radius, const std::string& name, std::uint64_t seed) {
  testing::RoomSequenceOptions ro;
  ro.name = name;
  const Eigen::Vector3d centre = rearranged ? Eigen::Vector3d(10, 0, 0) : Eigen::Vector3d::Zero();
  ro.world_from_cam = testing::CircleTrajectory(centre, radius, 0.0, 2 * M_PI, 60);
  RoomAgent a;
  a.seq = testing::MakeRoomSequence(LookAlikeRoom(rearranged), ro);
  a.submaps = testing::BuildSimulatedSubmaps(*a.seq, Windows(), Source(seed));
  return a;
}

TEST(VerifyLoop, LookAlikePlacesWithOtherFurnitureArrangementsAreRejected) {
  const RoomAgent a = MakeRoomAgent(false, 0.6, "agent_0", 3);
  const RoomAgent same = MakeRoomAgent(false, 0.45, "agent_1", 4);  // the same room
  const RoomAgent look = MakeRoomAgent(true, 0.45, "agent_2", 4);   // the look-alike
  int verified_same = 0, verified_look = 0, matched_look = 0;
  for (std::size_t k = 0; k < a.submaps.size(); ++k) {
    const KeyframeFeatures c = ExtractKeyframeFeatures(a.submaps[k], OrbOptions());
    const LoopVerification rs = VerifyLoop(ExtractKeyframeFeatures(same.submaps[k], OrbOptions()), c, {});
    const LoopVerification rl = VerifyLoop(ExtractKeyframeFeatures(look.submaps[k], OrbOptions()), c, {});
    std::printf("k=%zu same: %d inl %d/%d cons %.2f (%s) | look-alike: %d inl %d/%d cons %.2f (%s)\n", k,
                rs.verified, rs.num_inliers, rs.num_lifted, rs.depth_consistency, rs.failure.c_str(), rl.verified,
                rl.num_inliers, rl.num_lifted, rl.depth_consistency, rl.failure.c_str());
    verified_same += rs.verified;
    verified_look += rl.verified;
    matched_look += rl.num_inliers >= 25;
  }
  EXPECT_GE(verified_same, static_cast<int>(a.submaps.size()) - 1);
  EXPECT_EQ(verified_look, 0);
  // The look-alike does fool feature matching: the rejection is the dense check's.
  EXPECT_GT(matched_look, 0);
}

TEST(LoopVerificationOptions, BadFieldsAreNamed) {
  LoopVerificationOptions o;
  o.min_inliers = 2;
  try {
    o.Check();
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("--loop-inliers"), std::string::npos);
  }
  o = LoopVerificationOptions();
  o.match_ratio = 0;
  EXPECT_THROW(o.Check(), Error);
  o = LoopVerificationOptions();
  o.depth_tolerance = 1.5;
  EXPECT_THROW(o.Check(), Error);
  OrbOptions orb;
  orb.scale_factor = 1.0;
  EXPECT_THROW(orb.Check(), Error);
}

}  // namespace
}  // namespace magist3r
