// End to end, several agents: generated scene -> per-agent pipelines -> map
// server (loops across agents, linking, pose graph) -> evaluation.
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "magist3r/eval/evaluate_run.h"
#include "magist3r/io/dataset.h"
#include "magist3r/map/reconstruction.h"
#include "magist3r/util/check.h"
#include "magist3r/testing/scene_fixture.h"

namespace magist3r {
namespace {

// These tests check linking, the pose graph and the merges under the `mild`
// error model of the simulated source. Under the default `vggt-like` model
// the two agents of the shared-route scene at 320x180 are not linked (agent_1
// stays apart, coverage 50 %; docs/benchmarks.md, "Honest numbers"): linking
// under realistic errors is the open work of the many-agents issue, measured
// by scripts/bench_suite.sh, not hidden by these tests.
RunOptions MildRunOptions() {
  RunOptions opt;
  opt.pipeline.progress = false;
  SimulatedSourceOptions& so = opt.source.simulated;
  so = SimulatedSourceOptions::Preset("mild");
  // Close to the magnitudes the source had before its errors followed the
  // image cues: uniform per-pixel noise, about 1 % outliers, 2 % distortion.
  so.difficulty_gain = 0;
  so.outlier_fraction = 0.004;
  so.distortion_amplitude = 0.02;
  // Lock-step serving: the bounds below hold for the order in which agents
  // that keep pace are served, whatever the machine's load. Under
  // ThreadSanitizer (10x slower) the default 10 s wait for a lagging agent
  // fired and the look-alike scene, served in another order, linked falsely
  // (254 cm): the order matters to linking, and the scheduler's own tests
  // cover the bounded wait.
  opt.server.scheduler.max_wait_seconds = -1;
  return opt;
}

struct MultiOutcome {
  int components = 0;
  bool all_in_world = false;
  double joint_ate_cm = 0;  // of the agents in the world frame
  double coverage = 0;      // share of all agents' frames in the world frame
  int inter_loops = 0;
};

MultiOutcome RunFusion(const std::string& scene, bool pgo, const std::string& name,
                       const std::string& merge = "points") {
  const auto dataset = OpenDataset(scene);
  RunOptions opt = MildRunOptions();
  opt.server.optimize = pgo;
  opt.server.merge = ParseMergeStrategy(merge);
  const RunResult r = ReconstructAgents(*dataset, {"all"}, opt);
  const std::string out = e2e::TempFolder(name);
  WriteRunOutputs(out, r, opt, nlohmann::json::object());
  MultiOutcome o;
  o.components = static_cast<int>(r.server->report().components.size());
  o.inter_loops = r.server->report().accepted_inter;
  o.all_in_world = true;
  for (const AgentResult& a : r.agents) o.all_in_world = o.all_in_world && r.server->InWorld(a.agent);
  // Every agent is scored; one outside the world frame lowers the coverage.
  EvalOptions e;
  e.evaluate_reconstruction = false;
  const EvalResult eval = EvaluateRun(*dataset, out, e);
  o.joint_ate_cm = 100 * eval.trajectory.ate_joint.rmse;
  o.coverage = eval.team_coverage;
  // Full coverage means every agent is in the world frame; an agent outside
  // it leaves coverage below 1.
  if (o.coverage > 0.999) EXPECT_TRUE(o.all_in_world) << "coverage " << o.coverage;
  if (!o.all_in_world) EXPECT_LT(o.coverage, 1.0);
  std::printf("%s (merge %s, pgo %s): %d component(s), %d inter-agent loops, %s\n", name.c_str(), merge.c_str(),
              pgo ? "on" : "off", o.components, o.inter_loops, CoverageSummaryLine(eval).c_str());
  return o;
}

// A generated scene's overlap.json (the ground truth's overlap figures).
nlohmann::json OverlapJson(const std::string& scene) {
  std::ifstream in(scene + "/overlap.json");
  nlohmann::json j;
  in >> j;
  return j;
}

// Two agents walking 20 s each through a two-room apartment, the second
// half of each walk on a shared route: loops across the agents are found and
// verified, the component linker (PCM) links the two maps, and the pose graph
// makes the joint trajectory error lower than chaining alone. Measured with
// the pose graph: 1 component, coverage 100 %, joint ATE 7.1 cm over both
// agents (before the linker, under the same source: not linked, 3.1 cm over
// agent_0 alone). Without it the second link candidate fails the free-space
// check (19 % > 15 %): 2 components, coverage 50 %, 10.6 cm over agent_0.
TEST(MultiAgent, SharedRouteAgentsFindLoopsAndThePoseGraphHelps) {
  const std::string scene = e2e::GeneratedScene("shared_route", 2, 2, 600, 0.6, 5, 320, 180);
  const MultiOutcome with = RunFusion(scene, true, "pgo_on");
  const MultiOutcome without = RunFusion(scene, false, "pgo_off");
  EXPECT_GT(with.inter_loops, 0);
  EXPECT_TRUE(with.all_in_world);
  EXPECT_EQ(with.components, 1);
  EXPECT_GE(with.coverage, 0.95);
  EXPECT_GE(without.coverage, 0.5);
  EXPECT_LT(with.joint_ate_cm, without.joint_ate_cm);
  EXPECT_LT(with.joint_ate_cm, 10.0);
}

// The `joint` merge (the source re-run on frames of both agents) runs on the
// same scene and keeps the agents it places accurate; a source that cannot
// predict such windows (rgbd odometry needs consecutive frames) is refused
// with the reason.
TEST(MultiAgent, JointMergeRunsAndNeedsASourceThatSupportsIt) {
  const std::string scene = e2e::GeneratedScene("shared_route", 2, 2, 600, 0.6, 5, 320, 180);
  const MultiOutcome joint = RunFusion(scene, true, "joint", "joint");
  EXPECT_GE(joint.coverage, 0.3);
  EXPECT_LT(joint.joint_ate_cm, 15.0);
  if (joint.all_in_world) EXPECT_EQ(joint.components, 1);

  const auto dataset = OpenDataset(scene);
  RunOptions opt = MildRunOptions();
  opt.source.name = "rgbd";
  opt.server.merge = MergeStrategy::kJoint;
  try {
    ReconstructAgents(*dataset, {"all"}, opt);
    ADD_FAILURE() << "rgbd with --merge joint ran";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("--merge joint"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("rgbd"), std::string::npos) << e.what();
  }
}

// The MAGiSt3R paper's baseline (--final-ricp): each agent alone, then RICP
// between the final agent maps. It must link the second agent on a scene
// where they share a route, write its trajectory in the world frame and be
// evaluable. (How far off it is, is for the benchmarks: 0.5-2 m joint ATE
// on generated apartments, against centimetres with loops and the graph.)
TEST(MultiAgent, FinalRicpBaselineLinksTheAgentsOnWholeMaps) {
  const std::string scene = e2e::GeneratedScene("shared_route", 2, 2, 600, 0.6, 5, 320, 180);
  const auto dataset = OpenDataset(scene);
  RunOptions opt = MildRunOptions();
  opt.fusion = false;
  opt.final_ricp_baseline = true;
  // A coarser feature cloud and fewer RANSAC iterations than the defaults
  // (50000 points, 100000): with those this test took 18 minutes of a 2-core
  // CI run; the bound below is for a baseline that is metres off anyway.
  opt.final_ricp_max_points = 15000;
  opt.pipeline.aligner.ricp_max_iterations = 20000;
  const RunResult r = ReconstructAgents(*dataset, {"all"}, opt);
  ASSERT_EQ(r.agents.size(), 2u);
  ASSERT_TRUE(r.agents[1].in_world) << r.agents[1].link_failure;
  const std::string out = e2e::TempFolder("final_ricp");
  WriteRunOutputs(out, r, opt, nlohmann::json::object());
  EvalOptions e;
  e.evaluate_reconstruction = false;
  const double ate_cm = 100 * EvaluateRun(*dataset, out, e).trajectory.ate_joint.rmse;
  std::printf("final RICP baseline: joint ATE %.2f cm\n", ate_cm);
  EXPECT_TRUE(std::filesystem::exists(out + "/agent_1.tum"));
  EXPECT_TRUE(std::isfinite(ate_cm));
  // Measured 170 cm (2026-12-16, mild source): metres off, as in the suite,
  // but in the right part of the 10 m apartment; 400 cm fails a RICP that
  // puts the second agent into another room.
  EXPECT_LT(ate_cm, 400.0);
}

// Agents in rooms that look alike (same size, furniture and textures) and
// whose walks share no route (they still see into each other's room through
// the doors): a merge, if any, must be right, never a false one. Before the
// free-space check this scene produced a merge 2.5 m off.
TEST(MultiAgent, LookAlikeRoomsDoNotProduceAFalseMerge) {
  const std::string scene =
      e2e::GeneratedScene("look_alike", 2, 2, 450, 0.0, 11, 320, 180, /*look_alike=*/true);
  const nlohmann::json ground_truth = OverlapJson(scene);
  // Share of agent 0's observed surface that agent 1 observed too.
  const double overlap = ground_truth["pairwise"][0][1].get<double>();
  // The walks do see where the rooms differ: a false link here is the
  // linking's fault (overlap.json "look_alike", from the ground truth).
  ASSERT_TRUE(ground_truth.contains("look_alike")) << ground_truth.dump().substr(0, 300);
  EXPECT_TRUE(ground_truth["look_alike"]["distinguishable"].get<bool>()) << ground_truth["look_alike"].dump();
  const MultiOutcome o = RunFusion(scene, true, "look_alike");
  if (o.all_in_world) {
    EXPECT_LT(o.joint_ate_cm, 15.0) << "a merge between look-alike rooms that is wrong";
  } else {
    EXPECT_EQ(o.components, 2);
  }
  if (overlap < 0.02) EXPECT_FALSE(o.all_in_world) << "agents that saw nothing in common were merged";
}

// Agents from two different apartments never saw the same place: they end
// as two components, reported as such, each in a frame of its own.
TEST(MultiAgent, AgentsThatNeverMeetStayApart) {
  const std::string a = e2e::GeneratedScene("shared_route", 2, 2, 600, 0.6, 5, 320, 180);
  const std::string b = e2e::GeneratedScene("elsewhere", 1, 2, 300, 0.5, 99, 320, 180);
  Dataset both;
  both.root = "two apartments";
  auto da = OpenDataset(a), db = OpenDataset(b);
  for (auto& s : da->agents)
    if (s->name() == "agent_0") both.agents.push_back(std::move(s));
  for (auto& s : db->agents)
    if (s->name() == "agent_1") both.agents.push_back(std::move(s));
  ASSERT_EQ(both.agents.size(), 2u);
  RunOptions opt = MildRunOptions();
  const RunResult r = ReconstructAgents(both, {"all"}, opt);
  EXPECT_EQ(r.server->report().components.size(), 2u) << r.server->report().Summary();
  EXPECT_TRUE(r.server->InWorld("agent_0"));
  EXPECT_FALSE(r.server->InWorld("agent_1"));
  const std::string out = e2e::TempFolder("apart");
  const nlohmann::json run = WriteRunOutputs(out, r, opt, nlohmann::json::object());
  EXPECT_FALSE(run["agents"]["agent_1"]["in_world"].get<bool>());
  EXPECT_TRUE(std::filesystem::exists(out + "/agent_1.component1.tum"));
  EXPECT_FALSE(std::filesystem::exists(out + "/agent_1.tum"));
}

}  // namespace
}  // namespace magist3r
