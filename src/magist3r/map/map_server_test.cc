#include <cmath>

#include <gtest/gtest.h>

#include "magist3r/frontend/simulated_source.h"
#include "magist3r/frontend/testing_scene.h"
#include "magist3r/geometry/umeyama.h"
#include "magist3r/map/agent_pipeline.h"
#include "magist3r/map/map_server.h"
#include "magist3r/util/check.h"

namespace magist3r {
namespace {

AgentPipelineOptions Options() {
  AgentPipelineOptions o;
  o.window.frame_stride = 2;
  o.window.window_size = 5;
  o.progress = false;
  return o;
}

// Runs agents through pipelines feeding one server; returns per-agent
// sequences so that the test can compare with ground truth.
void RunAgents(MapServer& server, std::vector<std::unique_ptr<AgentSequence>>& seqs) {
  for (const auto& s : seqs) server.RegisterAgent(s->name());
  for (const auto& s : seqs) {
    SimulatedSourceOptions so;
    so.width = 0;
    SimulatedSource source(so);
    AgentPipeline pipeline(*s, source, Options());
    pipeline.SetSubmapCallback([&server](const AgentMap& map, int index) {
      server.Submit(MakeSubmapMessage(map, index));
    });
    pipeline.Run();
  }
  server.Finish();
}

TEST(MapServer, TwoAgentsInOneRoomEndInOneWorldFrame) {
  testing::BoxRoomOptions a, b;
  a.width = b.width = 320;
  a.height = b.height = 240;
  a.num_frames = b.num_frames = 40;
  a.name = "agent_a";
  b.name = "agent_b";
  b.start_angle = 1.2;  // starts elsewhere on the circle, walks over a's path
  std::vector<std::unique_ptr<AgentSequence>> seqs;
  seqs.push_back(testing::MakeBoxRoomSequence(a));
  seqs.push_back(testing::MakeBoxRoomSequence(b));
  MapServer server(MapServerOptions{});
  RunAgents(server, seqs);

  const MapServerReport& r = server.report();
  EXPECT_GE(r.accepted_inter, 1) << r.Summary();
  ASSERT_EQ(r.components.size(), 1u) << r.Summary();
  EXPECT_TRUE(server.InWorld("agent_a"));
  EXPECT_TRUE(server.InWorld("agent_b"));
  // One Sim(3) for both agents aligns them to the ground truth: the agents
  // agree with each other, not only with themselves.
  std::vector<Eigen::Vector3d> est, gt;
  for (const auto& s : seqs) {
    const AgentMap& map = server.agent_map(s->name());
    const std::vector<int> submaps = server.SubmapsIn(s->name(), 0);
    const Trajectory t = map.TrajectoryOf(submaps);
    const std::vector<int> frames = map.FramesOf(submaps);
    for (std::size_t i = 0; i < t.size(); ++i) {
      est.push_back(t[i].world_from_cam.translation);
      gt.push_back(s->GroundTruthWorldFromCam(frames[i])->translation);
    }
  }
  const Sim3Alignment align = EstimateSim3(est, gt);
  ASSERT_TRUE(align.success);
  EXPECT_LT(align.rms_residual, 0.05) << "joint ATE " << align.rms_residual << " m";
  EXPECT_GT(server.WorldCloud(0.02).size(), 1000u);
}

TEST(MapServer, AnAgentAloneIsItsOwnWorld) {
  testing::BoxRoomOptions a;
  a.num_frames = 20;
  std::vector<std::unique_ptr<AgentSequence>> seqs;
  seqs.push_back(testing::MakeBoxRoomSequence(a));
  MapServer server(MapServerOptions{});
  RunAgents(server, seqs);
  EXPECT_EQ(server.report().components.size(), 1u);
  EXPECT_EQ(server.report().submaps, 3);  // frames 0,2,..,18 in windows of 5 sharing 1
  EXPECT_TRUE(server.InWorld("agent_0"));
}

TEST(MapServer, BadOptionsAndUnknownAgents) {
  MapServerOptions o;
  o.merge = "glue";
  EXPECT_THROW(MapServer{o}, Error);
  MapServer server(MapServerOptions{});
  server.RegisterAgent("a");
  EXPECT_THROW(server.RegisterAgent("a"), Error);
  server.Finish();
  EXPECT_THROW(server.agent_map("nobody"), Error);
}

}  // namespace
}  // namespace magist3r
