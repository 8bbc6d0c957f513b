#include <map>
#include <string>

#include <gtest/gtest.h>

#include "magist3r/eval/loop_evaluation.h"
#include "magist3r/util/check.h"

namespace magist3r {
namespace {

// A camera at `x` (metres) looking along +z (yaw 0) or turned by `yaw_deg`,
// facing a wall at z = 3 (flat GT depth when `with_depth`).
LoopGroundTruthKeyframe Keyframe(const std::string& agent, int id, double x, double yaw_deg, bool with_depth) {
  LoopGroundTruthKeyframe k;
  k.agent = agent;
  k.submap_id = id;
  k.camera = PinholeCamera::FromFov(64, 48, 60 * M_PI / 180);
  const Eigen::Matrix3d R = Eigen::AngleAxisd(yaw_deg * M_PI / 180, Eigen::Vector3d::UnitY()).toRotationMatrix();
  k.world_from_cam = Rigid3d(R, Eigen::Vector3d(x, 0, 0));
  if (with_depth) {
    k.depth = DepthImage(64, 48, 1, 0.0f);
    for (int v = 0; v < 48; ++v)
      for (int u = 0; u < 64; ++u) {
        // Ray hits the plane z = 3 in the world.
        const Eigen::Vector3d d = R * k.camera.Ray(Eigen::Vector2d(u, v));
        if (d.z() > 1e-6) k.depth.at(u, v) = static_cast<float>(3.0 / d.z());  // z-depth: ray z = 1 in camera
      }
  }
  return k;
}

TEST(ViewOverlap, IdenticalViewsOverlapFullyOppositeOnesNot) {
  LoopEvaluationOptions o;
  for (bool depth : {true, false}) {
    const auto a = Keyframe("a", 0, 0, 0, depth);
    EXPECT_NEAR(ViewOverlap(a, a, o), 1.0, 1e-9) << depth;
    EXPECT_NEAR(ViewOverlap(a, Keyframe("b", 0, 0, 180, depth), o), 0.0, 1e-9) << depth;
    const double half = ViewOverlap(a, Keyframe("b", 0, 1.0, 0, depth), o);
    EXPECT_GT(half, 0.3) << depth;
    EXPECT_LT(half, 0.9) << depth;
  }
}

TEST(EvaluateLoops, CountsTruePositivesFalsePositivesAndMisses) {
  std::vector<LoopGroundTruthKeyframe> k = {
      Keyframe("a", 0, 0, 0, true),    Keyframe("a", 1, 5, 0, true),   Keyframe("a", 5, 0.2, 0, true),
      Keyframe("b", 0, 0.1, 0, true),  Keyframe("b", 1, 5.1, 0, true), Keyframe("b", 2, 0, 180, false),
  };
  LoopEvaluationOptions o;
  o.temporal_exclusion = 2;  // a/0 - a/1 is excluded, a/0 - a/5 is not
  // True loops: a0-a5, a0-b0, a5-b0, a1-b1. Detected: a0-b0 (twice, both
  // orders), a1-b1, a1-b0 (false), a0-a1 (excluded, ignored).
  const std::vector<LoopPair> detected = {
      {"b", 0, "a", 0}, {"a", 0, "b", 0}, {"b", 1, "a", 1}, {"b", 0, "a", 1}, {"a", 1, "a", 0}};
  const LoopEvaluation e = EvaluateLoops(k, detected, o);
  EXPECT_EQ(e.num_pairs, 15 - 4);  // a0-a1, b0-b1, b0-b2, b1-b2 excluded
  EXPECT_EQ(e.true_loops, 4);
  EXPECT_EQ(e.detected, 3);
  EXPECT_EQ(e.true_positives, 2);
  EXPECT_EQ(e.false_positives, 1);
  EXPECT_NEAR(e.precision, 2.0 / 3, 1e-12);
  EXPECT_NEAR(e.recall, 0.5, 1e-12);
  ASSERT_EQ(e.false_positive_pairs.size(), 1u);
  EXPECT_EQ(e.false_positive_pairs[0].submap_b, 1);
  // The true loops not detected: a0-a5 and a5-b0, with their overlaps.
  ASSERT_EQ(e.missed_pairs.size(), 2u);
  EXPECT_EQ(e.missed_pairs[0].agent_a + std::to_string(e.missed_pairs[0].submap_a) + e.missed_pairs[0].agent_b +
                std::to_string(e.missed_pairs[0].submap_b),
            "a0a5");
  EXPECT_EQ(e.missed_pairs[1].agent_a + std::to_string(e.missed_pairs[1].submap_a) + e.missed_pairs[1].agent_b +
                std::to_string(e.missed_pairs[1].submap_b),
            "a5b0");
  ASSERT_EQ(e.missed_overlaps.size(), 2u);
  for (double v : e.missed_overlaps) EXPECT_GE(v, o.min_overlap);
}

TEST(EvaluateLoops, InterAgentOnlyLeavesOutSameAgentPairs) {
  std::vector<LoopGroundTruthKeyframe> k = {
      Keyframe("a", 0, 0, 0, true),   Keyframe("a", 1, 5, 0, true),   Keyframe("a", 5, 0.2, 0, true),
      Keyframe("b", 0, 0.1, 0, true), Keyframe("b", 1, 5.1, 0, true), Keyframe("b", 2, 0, 180, false),
  };
  // a0-a5: a true intra-agent loop outside the temporal exclusion, detected;
  // a1-a5: a false intra-agent detection; a0-b0: true, a1-b0: false.
  const std::vector<LoopPair> detected = {
      {"a", 5, "a", 0}, {"a", 1, "a", 5}, {"a", 0, "b", 0}, {"b", 0, "a", 1}};
  LoopEvaluationOptions o;
  const LoopEvaluation all = EvaluateLoops(k, detected, o);
  EXPECT_EQ(all.num_pairs, 11);
  EXPECT_EQ(all.true_loops, 4);
  EXPECT_EQ(all.detected, 4);
  EXPECT_EQ(all.true_positives, 2);
  EXPECT_EQ(all.false_positives, 2);
  o.inter_agent_only = true;
  const LoopEvaluation inter = EvaluateLoops(k, detected, o);
  EXPECT_EQ(inter.num_pairs, 9);   // 3 x 3
  EXPECT_EQ(inter.true_loops, 3);  // a0-b0, a5-b0, a1-b1
  EXPECT_EQ(inter.detected, 2);
  EXPECT_EQ(inter.true_positives, 1);
  EXPECT_EQ(inter.false_positives, 1);
  EXPECT_NEAR(inter.precision, 0.5, 1e-12);
  EXPECT_NEAR(inter.recall, 1.0 / 3, 1e-12);
  ASSERT_EQ(inter.false_positive_pairs.size(), 1u);
  EXPECT_EQ(inter.false_positive_pairs[0].agent_a, "b");
  // By pair of agents: the one pair a - b holds all of it.
  ASSERT_EQ(inter.by_agent_pair.size(), 1u);
  EXPECT_EQ(inter.by_agent_pair[0].agent_a, "a");
  EXPECT_EQ(inter.by_agent_pair[0].agent_b, "b");
  EXPECT_EQ(inter.by_agent_pair[0].true_loops, 3);
  EXPECT_EQ(inter.by_agent_pair[0].detected, 2);
  EXPECT_EQ(inter.by_agent_pair[0].true_positives, 1);
  EXPECT_NEAR(inter.by_agent_pair[0].recall, 1.0 / 3, 1e-12);
  // Even with no temporal exclusion, no same-agent pair is counted.
  o.temporal_exclusion = 0;
  EXPECT_EQ(EvaluateLoops(k, detected, o).num_pairs, 9);
}

TEST(EvaluateLoops, RecallByPairOfAgents) {
  // c sees what a sees (two true loops with a, one with b); nobody sees d's
  // view; the run found c - a once and one false c - d loop.
  std::vector<LoopGroundTruthKeyframe> k = {
      Keyframe("a", 0, 0, 0, true),    Keyframe("b", 0, 5, 0, true), Keyframe("c", 0, 0.1, 0, true),
      Keyframe("c", 3, 5.1, 0, true),  Keyframe("a", 4, 5.05, 0, true), Keyframe("d", 0, 20, 180, true),
  };
  const std::vector<LoopPair> detected = {{"c", 0, "a", 0}, {"d", 0, "c", 3}};
  LoopEvaluationOptions o;
  o.inter_agent_only = true;
  const LoopEvaluation e = EvaluateLoops(k, detected, o);
  std::map<std::string, AgentPairLoops> by;
  for (const AgentPairLoops& p : e.by_agent_pair) by[p.agent_a + p.agent_b] = p;
  ASSERT_EQ(by.size(), 4u) << "a-b, a-c, b-c, c-d";
  EXPECT_EQ(by["ab"].true_loops, 1);  // a4 - b0
  EXPECT_EQ(by["ab"].detected, 0);
  EXPECT_EQ(by["ac"].true_loops, 2);  // a0 - c0, a4 - c3
  EXPECT_EQ(by["ac"].true_positives, 1);
  EXPECT_NEAR(by["ac"].recall, 0.5, 1e-12);
  EXPECT_EQ(by["bc"].true_loops, 1);  // b0 - c3
  EXPECT_EQ(by["cd"].true_loops, 0);
  EXPECT_EQ(by["cd"].detected, 1);
  EXPECT_NEAR(by["cd"].precision, 0.0, 1e-12);
  EXPECT_NEAR(by["cd"].recall, 1.0, 1e-12);  // nothing to find
  int sum = 0;
  for (const AgentPairLoops& p : e.by_agent_pair) sum += p.true_loops;
  EXPECT_EQ(sum, e.true_loops);
}

// Keyframes that look away from each other, but whose windows end where the
// other's begins: a true loop by the windows' frames, not by the keyframes.
TEST(EvaluateLoops, OtherViewsOfTheWindowsMakeATrueLoop) {
  LoopGroundTruthKeyframe a = Keyframe("a", 0, 0, 90, true);
  LoopGroundTruthKeyframe b = Keyframe("b", 0, 0.1, -90, true);
  const std::vector<LoopPair> detected = {{"a", 0, "b", 0}};
  LoopEvaluationOptions o;
  o.inter_agent_only = true;
  const LoopEvaluation keyframes = EvaluateLoops({a, b}, detected, o);
  EXPECT_EQ(keyframes.true_loops, 0);
  EXPECT_EQ(keyframes.false_positives, 1);
  a.other_views = {Keyframe("a", 0, 0, 0, true), Keyframe("a", 0, 0, 180, true)};
  b.other_views = {Keyframe("b", 0, -5, 0, true), Keyframe("b", 0, 0.1, 0, true)};
  const LoopEvaluation windows = EvaluateLoops({a, b}, detected, o);
  EXPECT_EQ(windows.true_loops, 1);
  EXPECT_EQ(windows.true_positives, 1);
  EXPECT_EQ(windows.false_positives, 0);
  // Windows that share no view stay apart.
  b.other_views = {Keyframe("b", 0, -5, 0, true)};
  a.other_views = {Keyframe("a", 0, 0, 180, true)};
  EXPECT_EQ(EvaluateLoops({a, b}, detected, o).true_loops, 0);
}

TEST(EvaluateLoops, UnknownKeyframeIsAnError) {
  std::vector<LoopGroundTruthKeyframe> k = {Keyframe("a", 0, 0, 0, true)};
  EXPECT_THROW(EvaluateLoops(k, {{"a", 0, "c", 3}}, LoopEvaluationOptions()), Error);
  LoopEvaluationOptions o;
  o.min_overlap = 0;
  EXPECT_THROW(o.Check(), Error);
}

}  // namespace
}  // namespace magist3r
