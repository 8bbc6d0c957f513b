#include <chrono>
#include <map>
#include <cmath>
#include <set>
#include <thread>

#include <gtest/gtest.h>

#include "magist3r/frontend/simulated_source.h"
#include "magist3r/testing/testing_scene.h"
#include "magist3r/geometry/umeyama.h"
#include "magist3r/map/agent_pipeline.h"
#include "magist3r/map/map_server.h"
#include "magist3r/util/check.h"

// These tests check the mechanics under the `mild` error model of the simulated
// source (no drifting biases), against bounds derived for it; the default
// `vggt-like` model is exercised end to end in tests/e2e.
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
  // (the server may ask for joint windows while the agents run)
  for (const auto& s : seqs) server.RegisterAgent(s->name());
  for (const auto& s : seqs) {
    SimulatedSourceOptions so = SimulatedSourceOptions::Preset("mild");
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

// The two box-room agents of the tests below.
std::vector<std::unique_ptr<AgentSequence>> TwoBoxRoomAgents() {
  testing::BoxRoomOptions a, b;
  a.width = b.width = 320;
  a.height = b.height = 240;
  a.num_frames = b.num_frames = 40;
  a.name = "agent_a";
  b.name = "agent_b";
  b.start_angle = 1.2;
  std::vector<std::unique_ptr<AgentSequence>> seqs;
  seqs.push_back(testing::MakeBoxRoomSequence(a));
  seqs.push_back(testing::MakeBoxRoomSequence(b));
  return seqs;
}

// Root-mean-square distance of the world-component camera centres to the
// ground truth after one Sim(3) for all agents (joint ATE, metres).
double JointAte(const MapServer& server, const std::vector<std::unique_ptr<AgentSequence>>& seqs) {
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
  return align.success ? align.rms_residual : 1e9;
}

// A joint predictor over `seqs` with a simulated source, counting requests.
JointPredictor SimulatedJoint(const std::vector<std::unique_ptr<AgentSequence>>& seqs,
                              int* requests, std::vector<JointWindowRequest>* log = nullptr) {
  SimulatedSourceOptions so = SimulatedSourceOptions::Preset("mild");
  so.width = 0;
  auto source = std::make_shared<SimulatedSource>(so);
  return [source, &seqs, requests, log](const JointWindowRequest& r) {
    ++*requests;
    if (log) log->push_back(r);
    std::vector<std::pair<const AgentSequence*, int>> frames;
    for (const auto& f : r.frames) {
      const AgentSequence* seq = nullptr;
      for (const auto& s : seqs)
        if (s->name() == f.agent) seq = s.get();
      MAGIST3R_REQUIRE(seq != nullptr, "no agent ", f.agent);
      frames.emplace_back(seq, f.frame);
    }
    const WindowInput in = ReadJointWindow(frames, /*need_depth=*/true, r.window_index);
    return source->Predict(in);
  };
}

TEST(MapServer, JointMergeLinksTheAgentsThroughOneJointPrediction) {
  auto seqs = TwoBoxRoomAgents();
  MapServerOptions o;
  o.merge = MergeStrategy::kJoint;
  int requests = 0;
  std::vector<JointWindowRequest> log;
  MapServer server(o, nullptr, SimulatedJoint(seqs, &requests, &log));
  RunAgents(server, seqs);
  const MapServerReport& r = server.report();
  EXPECT_GE(r.accepted_inter, 1) << r.Summary();
  ASSERT_EQ(r.components.size(), 1u) << r.Summary();
  EXPECT_EQ(r.joint_windows, requests);
  ASSERT_GT(requests, 0);
  // Each request holds frames of the query side first, then the candidate
  // side, joint_frames_per_side each, with distinct window indices.
  for (std::size_t i = 0; i < log.size(); ++i) {
    ASSERT_EQ(log[i].frames.size(), 2u * o.merger.joint_frames_per_side);
    EXPECT_EQ(log[i].window_index, 1000000 + static_cast<int>(i));
  }
  EXPECT_LT(JointAte(server, seqs), 0.05) << r.Summary();
}

TEST(MapServer, JointMergeFailuresAreLoopFailuresNotCrashes) {
  auto seqs = TwoBoxRoomAgents();
  MapServerOptions o;
  o.merge = MergeStrategy::kJoint;
  o.merger.joint_fallback_points = false;  // the joint estimate alone (the paper's merge)
  int requests = 0;
  // A source whose frames cannot be read: every joint loop fails with the
  // reason, the run goes on and the agents stay apart.
  JointPredictor broken = [&requests](const JointWindowRequest& r) -> WindowPrediction {
    ++requests;
    MAGIST3R_REQUIRE(false, "frame ", r.frames[0].frame, " of agent ", r.frames[0].agent,
                     " is unreadable");
    return {};
  };
  MapServer server(o, nullptr, broken);
  RunAgents(server, seqs);
  const MapServerReport& r = server.report();
  ASSERT_GT(requests, 0);
  EXPECT_EQ(r.accepted_inter, 0);
  EXPECT_EQ(r.components.size(), 2u);
  bool reported = false;
  for (const LoopRecord& l : r.loops)
    reported = reported || l.failure.find("is unreadable") != std::string::npos;
  EXPECT_TRUE(reported);
}

// A joint "network" that returns the candidate side (the frames after the
// query's per_side) shifted by the query keyframe's median depth.
JointPredictor ShiftedCandidateSide(JointPredictor inner, int per_side) {
  return [inner, per_side](const JointWindowRequest& r) {
    WindowPrediction p = inner(r);
    std::vector<float> depths;
    for (float d : p.frames[0].depth.data)
      if (d > 0) depths.push_back(d);
    std::nth_element(depths.begin(), depths.begin() + depths.size() / 2, depths.end());
    const float shift = depths[depths.size() / 2];
    for (std::size_t i = per_side; i < p.frames.size(); ++i) {
      p.frames[i].window_from_cam.translation.x() += shift;
      for (Eigen::Vector3f& x : p.frames[i].point_map) x.x() += shift;
    }
    return p;
  };
}

TEST(MapServer, JointMergeRefusesAnEstimateThatContradictsTheFeatureMatches) {
  auto seqs = TwoBoxRoomAgents();
  MapServerOptions o;
  o.merge = MergeStrategy::kJoint;
  o.merger.joint_fallback_points = false;  // the joint estimate alone (the paper's merge)
  int requests = 0;
  // A "network" that returns the candidate side shifted by the scene's depth:
  // the features disagree, so no loop is accepted.
  JointPredictor inner = SimulatedJoint(seqs, &requests);
  JointPredictor shifted = ShiftedCandidateSide(inner, o.merger.joint_frames_per_side);
  MapServer server(o, nullptr, shifted);
  RunAgents(server, seqs);
  const MapServerReport& r = server.report();
  ASSERT_GT(requests, 0);
  EXPECT_EQ(r.accepted_inter, 0) << r.Summary();
  bool reported = false;
  for (const LoopRecord& l : r.loops)
    reported = reported || l.failure.find("disagrees with the verified feature") != std::string::npos;
  EXPECT_TRUE(reported);
}

TEST(MapServer, JointFallbackKeepsTheFeatureEstimateWhereTheJointOneFails) {
  // The same shifted "network" with joint_fallback_points: the loops are
  // accepted on the feature matches' own estimate, each says why the joint
  // one failed, and the agents are linked where they truly are.
  auto seqs = TwoBoxRoomAgents();
  MapServerOptions o;
  o.merge = MergeStrategy::kJoint;
  o.merger.joint_fallback_points = true;
  int requests = 0;
  JointPredictor inner = SimulatedJoint(seqs, &requests);
  JointPredictor shifted = ShiftedCandidateSide(inner, o.merger.joint_frames_per_side);
  MapServer server(o, nullptr, shifted);
  RunAgents(server, seqs);
  const MapServerReport& r = server.report();
  ASSERT_GT(requests, 0);
  EXPECT_GE(r.accepted_inter, 1) << r.Summary();
  EXPECT_EQ(r.joint_fallbacks, r.accepted_inter + r.accepted_intra) << r.Summary();
  int fallbacks = 0;
  for (const LoopRecord& l : r.loops) {
    if (l.merge_fallback.empty()) continue;
    ++fallbacks;
    EXPECT_TRUE(l.accepted);
    EXPECT_NE(l.merge_fallback.find("disagrees with the verified feature"), std::string::npos) << l.merge_fallback;
  }
  EXPECT_EQ(fallbacks, r.joint_fallbacks);
  ASSERT_EQ(r.components.size(), 1u) << r.Summary();
  EXPECT_LT(JointAte(server, seqs), 0.05) << r.Summary();
}

// The simulated source knows a joint window's relative pose only as far as
// its frames see the same place. A "network" asked about frames of the
// candidate agent that see least of the query's keyframe answers with a
// (confidently) wrong relative pose; the server must refuse every such loop.
TEST(MapServer, JointFallbackStopsWhereTheJointEstimateTurnsASideRound) {
  // A "network" that turns the candidate side half round (about the window
  // frame's vertical axis): the joint estimate is 180 degrees from the
  // feature matches, beyond joint_fallback_max_rotation_deg, so no loop falls
  // back and none is accepted.
  auto seqs = TwoBoxRoomAgents();
  MapServerOptions o;
  o.merge = MergeStrategy::kJoint;
  ASSERT_TRUE(o.merger.joint_fallback_points);
  int requests = 0;
  JointPredictor inner = SimulatedJoint(seqs, &requests);
  const int per_side = o.merger.joint_frames_per_side;
  JointPredictor turned = [inner, per_side](const JointWindowRequest& r) {
    WindowPrediction p = inner(r);
    const Eigen::Matrix3d R = Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitY()).toRotationMatrix();
    for (std::size_t i = per_side; i < p.frames.size(); ++i) {
      Rigid3d& w = p.frames[i].window_from_cam;
      w = Rigid3d(Eigen::Quaterniond(R * w.rotation.toRotationMatrix()), R * w.translation);
      for (Eigen::Vector3f& x : p.frames[i].point_map) x = (R.cast<float>() * x).eval();
    }
    return p;
  };
  MapServer server(o, nullptr, turned);
  RunAgents(server, seqs);
  const MapServerReport& r = server.report();
  ASSERT_GT(requests, 0);
  EXPECT_EQ(r.accepted_inter, 0) << r.Summary();
  EXPECT_EQ(r.joint_fallbacks, 0) << r.Summary();
  bool reported = false;
  for (const LoopRecord& l : r.loops)
    reported = reported || l.failure.find("too far from them for the points fallback") != std::string::npos;
  EXPECT_TRUE(reported) << r.Summary();
}

TEST(MapServer, JointMergeRefusesAJointWindowWithoutCommonView) {
  auto seqs = TwoBoxRoomAgents();
  MapServerOptions o;
  o.merge = MergeStrategy::kJoint;
  o.merger.joint_fallback_points = false;  // the joint estimate alone (the paper's merge)
  int requests = 0;
  JointPredictor inner = SimulatedJoint(seqs, &requests);
  const auto& seqs_ref = seqs;
  JointPredictor elsewhere = [inner, &seqs_ref](const JointWindowRequest& r) {
    JointWindowRequest moved = r;
    const AgentSequence& a = *seqs_ref[0];
    const AgentSequence& b = *seqs_ref[1];
    const std::string& query_agent = r.frames.front().agent;
    const AgentSequence& q = query_agent == a.name() ? a : b;
    const AgentSequence& c = query_agent == a.name() ? b : a;
    const DepthImage dq = q.ReadDepth(r.frames.front().frame);
    const Rigid3d pq = *q.GroundTruthWorldFromCam(r.frames.front().frame);
    // The candidate agent's frame that sees least of the query's keyframe.
    int best = 0;
    double best_overlap = 2;
    for (int f = 0; f < c.NumFrames(); ++f) {
      const double ov = GroundTruthViewOverlap(dq, q.Camera(), pq, c.ReadDepth(f), c.Camera(),
                                               *c.GroundTruthWorldFromCam(f));
      if (ov < best_overlap) best_overlap = ov, best = f;
    }
    EXPECT_LT(best_overlap, 0.3);
    for (auto& f : moved.frames)
      if (f.agent == c.name()) f.frame = best;
    return inner(moved);
  };
  MapServer server(o, nullptr, elsewhere);
  RunAgents(server, seqs);
  const MapServerReport& r = server.report();
  ASSERT_GT(requests, 0);
  EXPECT_EQ(r.accepted_inter, 0) << r.Summary();
  EXPECT_GT(r.components.size(), 1u) << r.Summary();
}

TEST(MapServer, TwoAgentsInOneRoomEndInOneWorldFrame) {
  // agent_b starts elsewhere on the circle and walks over a's path.
  auto seqs = TwoBoxRoomAgents();
  MapServer server(MapServerOptions{});
  RunAgents(server, seqs);

  const MapServerReport& r = server.report();
  EXPECT_GE(r.accepted_inter, 1) << r.Summary();
  ASSERT_EQ(r.components.size(), 1u) << r.Summary();
  EXPECT_TRUE(server.InWorld("agent_a"));
  EXPECT_TRUE(server.InWorld("agent_b"));
  // One Sim(3) for both agents aligns them to the ground truth: the agents
  // agree with each other, not only with themselves.
  const double ate = JointAte(server, seqs);
  EXPECT_LT(ate, 0.05) << "joint ATE " << ate << " m";
  EXPECT_GT(server.WorldCloud(0.02).size(), 1000u);
}

// --revalidate-links 1 (every link, whatever its loops): the link is checked
// again after every submap of its sides; a true one survives every check.
TEST(MapServer, ATrueLinkSurvivesItsFreeSpaceRechecks) {
  auto seqs = TwoBoxRoomAgents();
  MapServerOptions o;
  o.revalidate_links_every = 1;
  o.revalidate_below_loops = 1000;
  MapServer server(o);
  RunAgents(server, seqs);
  const MapServerReport& r = server.report();
  EXPECT_GE(r.revalidations, 1) << r.Summary();
  EXPECT_EQ(r.refuted_links, 0) << r.Summary();
  ASSERT_EQ(r.components.size(), 1u) << r.Summary();
  const double ate = JointAte(server, seqs);
  EXPECT_LT(ate, 0.05) << "joint ATE " << ate << " m";
  o.revalidate_links_every = -1;
  EXPECT_THROW(MapServer bad(o), Error);
  o.revalidate_links_every = 1;
  o.revalidate_below_loops = 0;
  EXPECT_THROW(MapServer bad(o), Error);
}

TEST(MapServer, CloudVerificationFindsTheLoopsThatFeatureMatchingMisses) {
  // No candidate can pass feature verification (an impossible inlier count):
  // the loops must come from the submaps' clouds, or not at all.
  auto seqs = TwoBoxRoomAgents();
  MapServerOptions o;
  o.loop.verification.min_inliers = 100000;
  o.cloud_verification = false;
  {
    MapServer server(o);
    RunAgents(server, seqs);
    EXPECT_EQ(server.report().verified, 0) << server.report().Summary();
    EXPECT_EQ(server.report().components.size(), 2u) << server.report().Summary();
  }
  o.cloud_verification = true;
  MapServer server(o);
  RunAgents(server, seqs);
  const MapServerReport& r = server.report();
  EXPECT_GE(r.cloud_verified, 2) << r.Summary();
  EXPECT_LE(r.cloud_tried, o.cloud_max_per_query * r.submaps);
  int cloud_records = 0;
  for (const LoopRecord& l : r.loops) {
    if (!l.verified) continue;
    EXPECT_TRUE(l.cloud_verified);
    ++cloud_records;
  }
  EXPECT_EQ(cloud_records, r.cloud_verified);
  ASSERT_EQ(r.components.size(), 1u) << r.Summary();
  const double ate = JointAte(server, seqs);
  EXPECT_LT(ate, 0.08) << "joint ATE " << ate << " m";
}

TEST(MapServer, LoopProposalsVerifyThePairsAWaitingLoopPutsAtOnePlace) {
  // Retrieval gives each query its best candidate only, and a link needs
  // more agreeing loops than retrieval finds: the box-room agents stay apart
  // unless the waiting loops' hypothesis proposes the other pairs that see
  // the same place.
  auto seqs = TwoBoxRoomAgents();
  MapServerOptions o;
  o.loop.database.top_k = 1;
  o.linker.min_link_loops = 7;
  int retrieved = 0;
  {
    MapServer server(o);
    RunAgents(server, seqs);
    const MapServerReport& r = server.report();
    EXPECT_EQ(r.proposals_tried, 0);
    ASSERT_EQ(r.components.size(), 2u) << r.Summary();
    for (const LoopRecord& l : r.loops) retrieved += l.verified && l.query_agent != l.candidate_agent;
    ASSERT_LT(retrieved, o.linker.min_link_loops);
  }
  // (The box room's agents turn on the spot: a wide radius and angle.)
  o.loop_proposals = 8;
  o.proposal_radius_relative = 2;
  o.proposal_max_angle_deg = 60;
  MapServer server(o);
  RunAgents(server, seqs);
  const MapServerReport& r = server.report();
  int proposed = 0, waiting = 0;
  std::set<std::pair<std::string, std::string>> pairs;
  for (const LoopRecord& l : r.loops) {
    const std::string q = l.query_agent + "/" + std::to_string(l.query_submap);
    const std::string c = l.candidate_agent + "/" + std::to_string(l.candidate_submap);
    EXPECT_TRUE(pairs.insert({std::min(q, c), std::max(q, c)}).second) << q << " <-> " << c << " tried twice";
    if (l.proposed_by >= 0) {
      EXPECT_LT(l.proposed_by, static_cast<int>(r.loops.size()));
      EXPECT_TRUE(r.loops[l.proposed_by].verified);
      EXPECT_LT(r.loops[l.proposed_by].proposed_by, 0);  // proposed by a retrieved loop
      EXPECT_NE(l.query_agent, l.candidate_agent);
      proposed += l.verified;
    } else {
      waiting += l.pending || l.linked_components || l.in_graph;
    }
  }
  EXPECT_GE(proposed, 1) << r.Summary();
  EXPECT_NE(r.Summary().find("loop proposals"), std::string::npos) << r.Summary();
  EXPECT_EQ(proposed, r.proposals_verified);
  EXPECT_LE(r.proposals_tried, o.loop_proposals * std::max(waiting, 1));
  ASSERT_EQ(r.components.size(), 1u) << r.Summary();
  const double ate = JointAte(server, seqs);
  EXPECT_LT(ate, 0.08) << "joint ATE " << ate << " m";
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

// The server thread starts in the constructor, before any agent registers:
// it must wait for them, not conclude that every agent is done. (It once
// stopped at once when it ran before RegisterAgent and dropped every submap.)
TEST(MapServer, AgentsThatRegisterLateAreStillServed) {
  testing::BoxRoomOptions a;
  a.num_frames = 20;
  std::vector<std::unique_ptr<AgentSequence>> seqs;
  seqs.push_back(testing::MakeBoxRoomSequence(a));
  MapServer server(MapServerOptions{});
  std::this_thread::sleep_for(std::chrono::milliseconds(100));
  RunAgents(server, seqs);
  EXPECT_EQ(server.report().submaps, 3);
  EXPECT_TRUE(server.InWorld("agent_0"));
}

// The messages an agent's pipeline sends, collected instead of submitted.
std::vector<SubmapMessage> MessagesOf(const AgentSequence& seq) {
  SimulatedSourceOptions so = SimulatedSourceOptions::Preset("mild");
  so.width = 0;
  SimulatedSource source(so);
  AgentPipeline pipeline(seq, source, Options());
  std::vector<SubmapMessage> out;
  pipeline.SetSubmapCallback([&out](const AgentMap& map, int index) { out.push_back(MakeSubmapMessage(map, index)); });
  pipeline.Run();
  return out;
}

void ExpectRefused(MapServer& server, SubmapMessage m, const std::string& needle) {
  try {
    server.Submit(std::move(m));
    ADD_FAILURE() << "accepted; expected an error naming " << needle;
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
  }
}

TEST(MapServer, BadRemoteInputIsRefusedWithTheFieldNamedAndNothingAcceptedIsLost) {
  testing::BoxRoomOptions a;
  a.num_frames = 20;
  const auto seq = testing::MakeBoxRoomSequence(a);
  const std::vector<SubmapMessage> m = MessagesOf(*seq);
  ASSERT_GE(m.size(), 3u);
  MapServer server(MapServerOptions{});
  server.RegisterAgent("agent_0");
  ExpectRefused(server, m[1], "out of order");
  server.Submit(m[0]);
  ExpectRefused(server, m[0], "duplicate");
  SubmapMessage bad = m[1];
  bad.agent_from_submap.scale = std::nan("");
  ExpectRefused(server, bad, "agent_from_submap");
  bad = m[1];
  bad.has_edge_to_previous = true;
  bad.edge_to_previous.target = 7;
  ExpectRefused(server, bad, "edge_to_previous");
  bad = m[1];
  bad.submap.keyframe = 99;
  ExpectRefused(server, bad, "submap.keyframe");
  bad = m[1];
  bad.agent = bad.submap.agent = "stranger";
  ExpectRefused(server, bad, "unregistered agent 'stranger'");
  {
    // Another view (--loop-views) with a point missing, or with views of its own.
    bad = m[1];
    KeyframeFeatures f = ExtractKeyframeFeatures(bad.submap, OrbOptions());
    bad.descriptor = CreateGlobalDescriptor({})->Compute(bad.submap, f);
    f.other_views = {f, f};
    f.other_views[1].points.pop_back();
    bad.features = std::make_shared<const KeyframeFeatures>(f);
    ExpectRefused(server, bad, "field features.other_views[1] has");
    f.other_views[1] = f.other_views[0];
    f.other_views[0].other_views = {f.other_views[1]};
    bad.features = std::make_shared<const KeyframeFeatures>(f);
    ExpectRefused(server, bad, "field features.other_views[0] has other views of its own");
  }
  EXPECT_THROW(server.RegisterAgent("agent_0"), Error);
  for (std::size_t i = 1; i < m.size(); ++i) server.Submit(m[i]);
  server.FinishAgent("agent_0");
  ExpectRefused(server, m[0], "after the agent finished");
  server.Finish();
  EXPECT_EQ(server.report().submaps, static_cast<int>(m.size()));
  EXPECT_EQ(server.agent_map("agent_0").NumSubmaps(), static_cast<int>(m.size()));
}

// An agent joins after the server has processed another agent's submaps
// (before, RegisterAgent aborted once the first submap had arrived).
TEST(MapServer, AnAgentMayJoinAfterOthersSubmapsWereProcessed) {
  testing::BoxRoomOptions a, b;
  a.num_frames = b.num_frames = 20;
  a.name = "agent_a";
  b.name = "agent_b";
  b.start_angle = 1.2;
  const auto sa = testing::MakeBoxRoomSequence(a);
  const auto sb = testing::MakeBoxRoomSequence(b);
  const std::vector<SubmapMessage> ma = MessagesOf(*sa), mb = MessagesOf(*sb);
  MapServer server(MapServerOptions{});
  server.RegisterAgent("agent_a");
  for (const SubmapMessage& m : ma) server.Submit(m);
  server.FinishAgent("agent_a");
  std::this_thread::sleep_for(std::chrono::milliseconds(300));  // let the server work on them
  server.RegisterAgent("agent_b");
  for (const SubmapMessage& m : mb) server.Submit(m);
  server.FinishAgent("agent_b");
  server.Finish();
  EXPECT_EQ(server.agents(), (std::vector<std::string>{"agent_a", "agent_b"}));
  EXPECT_EQ(server.report().submaps, static_cast<int>(ma.size() + mb.size()));
  EXPECT_TRUE(server.InWorld("agent_a"));
}

// Agents learn their optimised poses while running, not only after Finish.
TEST(MapServer, PublishesEachAgentsPosesWhileRunning) {
  testing::BoxRoomOptions a;
  a.num_frames = 20;
  const auto seq = testing::MakeBoxRoomSequence(a);
  const std::vector<SubmapMessage> m = MessagesOf(*seq);
  MapServer server(MapServerOptions{});
  EXPECT_EQ(server.Poses("agent_0").version, 0);
  server.RegisterAgent("agent_0");
  for (const SubmapMessage& msg : m) server.Submit(msg);
  // Not finished: the server publishes after every submap it processes.
  PublishedPoses p;
  for (int i = 0; i < 200 && p.world_from_submap.size() < m.size(); ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
    p = server.Poses("agent_0");
  }
  ASSERT_EQ(p.world_from_submap.size(), m.size());
  EXPECT_GT(p.version, 0);
  EXPECT_TRUE(p.in_world[0]);
  server.FinishAgent("agent_0");
  server.Finish();
  const PublishedPoses last = server.Poses("agent_0");
  EXPECT_GE(last.version, p.version);
  const AgentMap& map = server.agent_map("agent_0");
  for (int s = 0; s < map.NumSubmaps(); ++s)
    EXPECT_LT((last.world_from_submap[s].translation - map.WorldFromSubmap(s).translation).norm(), 1e-12);
  EXPECT_GT(server.report().bytes_received, 0);
  EXPECT_GE(server.report().bytes_received, server.report().max_submap_bytes);
}

// A silent agent (registered, sending nothing, not finished) does not stall
// the others: the server waits for it once (max_wait_seconds), then goes on.
// The order is logged with the logical clock, and a second server given that
// log reproduces the run exactly although the messages arrive the other way
// round.
TEST(MapServer, ASilentAgentDoesNotStallTheOthersAndTheLoggedOrderReplays) {
  const auto seqs = TwoBoxRoomAgents();
  const std::vector<SubmapMessage> ma = MessagesOf(*seqs[0]), mb = MessagesOf(*seqs[1]);
  ASSERT_GE(ma.size(), 3u);
  MapServerOptions o;
  o.scheduler.max_wait_seconds = 0.2;
  MapServer first(o);
  first.RegisterAgent("agent_a");
  first.RegisterAgent("agent_b");
  for (const SubmapMessage& m : ma) first.Submit(m);
  PublishedPoses p;
  for (int i = 0; i < 400 && p.world_from_submap.size() < ma.size(); ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
    p = first.Poses("agent_a");
  }
  ASSERT_EQ(p.world_from_submap.size(), ma.size()) << "agent_b's silence stalled agent_a";
  EXPECT_EQ(p.clock, static_cast<std::int64_t>(ma.size()) - 1);
  for (const SubmapMessage& m : mb) first.Submit(m);
  first.FinishAgent("agent_a");
  first.FinishAgent("agent_b");
  first.Finish();
  const std::vector<ScheduleEntry>& order = first.report().order;
  ASSERT_EQ(order.size(), ma.size() + mb.size());
  int timeouts = 0;
  for (std::size_t i = 0; i < order.size(); ++i) {
    EXPECT_EQ(order[i].clock, static_cast<std::int64_t>(i));
    EXPECT_EQ(order[i].agent, i < ma.size() ? "agent_a" : "agent_b") << i;
    timeouts += order[i].reason == ServeReason::kTimeout;
  }
  EXPECT_EQ(timeouts, 1);

  MapServerOptions r = o;
  for (const ScheduleEntry& e : order) r.scheduler.replay.emplace_back(e.agent, e.submap);
  MapServer replay(r);
  replay.RegisterAgent("agent_a");
  replay.RegisterAgent("agent_b");
  for (const SubmapMessage& m : mb) replay.Submit(m);  // the other way round
  for (const SubmapMessage& m : ma) replay.Submit(m);
  replay.FinishAgent("agent_a");
  replay.FinishAgent("agent_b");
  replay.Finish();
  ASSERT_EQ(replay.report().order.size(), order.size());
  for (std::size_t i = 0; i < order.size(); ++i) {
    EXPECT_EQ(replay.report().order[i].agent, order[i].agent);
    EXPECT_EQ(replay.report().order[i].submap, order[i].submap);
  }
  EXPECT_EQ(replay.report().accepted_inter, first.report().accepted_inter);
  for (const std::string agent : {"agent_a", "agent_b"}) {
    const AgentMap& x = first.agent_map(agent);
    const AgentMap& y = replay.agent_map(agent);
    ASSERT_EQ(x.NumSubmaps(), y.NumSubmaps());
    for (int i = 0; i < x.NumSubmaps(); ++i) {
      EXPECT_EQ(first.ComponentOf(agent, i), replay.ComponentOf(agent, i));
      EXPECT_LT((x.WorldFromSubmap(i).translation - y.WorldFromSubmap(i).translation).norm(), 1e-9)
          << agent << " submap " << i;
    }
  }
}

// The agent computes the keyframe's descriptor and features (MessageNeeds):
// the server does no image work, the keyframe's colour, confidence and point
// map stay home, and the run is the same as with features computed on the
// server.
TEST(MapServer, FeaturesComputedByTheAgentGiveTheSameRunWithSmallerMessages) {
  const auto seqs = TwoBoxRoomAgents();
  auto messages_of = [](const AgentSequence& seq, const MessageOptions* needs) {
    SimulatedSourceOptions so = SimulatedSourceOptions::Preset("mild");
    so.width = 0;
    SimulatedSource source(so);
    AgentPipeline pipeline(seq, source, Options());
    std::vector<SubmapMessage> out;
    pipeline.SetSubmapCallback([&](const AgentMap& map, int index) {
      out.push_back(needs ? MakeSubmapMessage(map, index, *needs) : MakeSubmapMessage(map, index));
    });
    pipeline.Run();
    return out;
  };
  MapServer on_server(MapServerOptions{}), on_agent(MapServerOptions{});
  const MessageOptions needs = on_agent.MessageNeeds();
  ASSERT_NE(needs.descriptor, nullptr);
  EXPECT_FALSE(needs.keyframe_dense);
  std::size_t bytes_server = 0, bytes_agent = 0, cloud_server = 0, cloud_agent = 0;
  for (MapServer* server : {&on_server, &on_agent}) {
    for (const auto& s : seqs) server->RegisterAgent(s->name());
    for (const auto& s : seqs) {
      for (SubmapMessage& m : messages_of(*s, server == &on_agent ? &needs : nullptr)) {
        if (server == &on_agent) {
          EXPECT_NE(m.features, nullptr);
          const DenseFrame* kf = m.submap.Dense(m.submap.Keyframe().frame);
          ASSERT_NE(kf, nullptr);
          EXPECT_FALSE(kf->depth.empty());
          EXPECT_TRUE(kf->rgb.empty() && kf->point_map.empty() && kf->confidence.empty());
        }
        (server == &on_agent ? bytes_agent : bytes_server) += MessageBytes(m);
        (server == &on_agent ? cloud_agent : cloud_server) +=
            m.submap.points.size() * (sizeof(Eigen::Vector3f) + 3 + sizeof(float));
        server->Submit(std::move(m));
      }
      server->FinishAgent(s->name());
    }
    server->Finish();
  }
  // The same clouds travel both ways; what differs is the keyframe's dense
  // data against its features.
  EXPECT_EQ(cloud_agent, cloud_server);
  // Measured 3.8 MB against 17.7 MB (2026-12-17).
  EXPECT_LT(bytes_agent - cloud_agent, (bytes_server - cloud_server) / 4);
  EXPECT_EQ(on_agent.report().bytes_received, static_cast<std::int64_t>(bytes_agent));
  ASSERT_GT(on_server.report().accepted_inter, 0);
  EXPECT_EQ(on_agent.report().candidates, on_server.report().candidates);
  EXPECT_EQ(on_agent.report().accepted_inter, on_server.report().accepted_inter);
  for (const auto& s : seqs) {
    const AgentMap& x = on_server.agent_map(s->name());
    const AgentMap& y = on_agent.agent_map(s->name());
    ASSERT_EQ(x.NumSubmaps(), y.NumSubmaps());
    for (int i = 0; i < x.NumSubmaps(); ++i)
      EXPECT_LT((x.WorldFromSubmap(i).translation - y.WorldFromSubmap(i).translation).norm(), 1e-9);
  }

  // A message with neither features nor the keyframe data to compute them,
  // or with a descriptor of another vocabulary, is refused naming the field.
  MapServer server(MapServerOptions{});
  server.RegisterAgent(seqs[0]->name());
  std::vector<SubmapMessage> m = messages_of(*seqs[0], &needs);
  SubmapMessage bad = m[0];
  bad.features = nullptr;
  ExpectRefused(server, bad, "field features is absent");
  bad = m[0];
  bad.descriptor.dimension = 7;
  ExpectRefused(server, bad, "field descriptor has dimension 7");
  server.Submit(m[0]);
  server.FinishAgent(seqs[0]->name());
  server.Finish();
  EXPECT_EQ(server.report().submaps, 1);
}

// Only the free-space check reads the keyframe's depth on the server, and it
// needs no more than LinkValidatorOptions::depth_width: the agent resizes the
// depth (nearest neighbour, the camera scaled with it). At 320 x 240 the
// depth travels at 256 x 192; the links and poses are those of the full
// depth, and the free-space check reads nearly the same share.
TEST(MapServer, TheKeyframeDepthTravelsAtTheWidthTheFreeSpaceCheckAsksFor) {
  const auto seqs = TwoBoxRoomAgents();
  MapServer full(MapServerOptions{}), small(MapServerOptions{});
  MessageOptions needs_full = full.MessageNeeds();
  needs_full.keyframe_depth_width = 0;
  const MessageOptions needs_small = small.MessageNeeds();
  ASSERT_EQ(needs_small.keyframe_depth_width, LinkValidatorOptions{}.depth_width);
  ASSERT_EQ(needs_small.keyframe_depth_width, 256);
  std::size_t bytes_full = 0, bytes_small = 0;
  for (MapServer* server : {&full, &small}) {
    const MessageOptions& needs = server == &small ? needs_small : needs_full;
    for (const auto& s : seqs) server->RegisterAgent(s->name());
    for (const auto& s : seqs) {
      SimulatedSourceOptions so = SimulatedSourceOptions::Preset("mild");
      so.width = 0;
      SimulatedSource source(so);
      AgentPipeline pipeline(*s, source, Options());
      pipeline.SetSubmapCallback([&](const AgentMap& map, int index) {
        SubmapMessage m = MakeSubmapMessage(map, index, needs);
        const DenseFrame* kf = m.submap.Dense(m.submap.Keyframe().frame);
        ASSERT_NE(kf, nullptr);
        const SubmapFrame& f = m.submap.Keyframe();
        if (server == &small) {
          ASSERT_EQ(kf->depth.width, 256);
          ASSERT_EQ(kf->depth.height, 192);
          EXPECT_EQ(kf->camera.width, 256);
          EXPECT_NEAR(kf->camera.fx, f.camera.fx * 0.8, 1e-9);
          // A pixel of the small map holds the depth of the full map's pixel
          // under its centre.
          const DenseFrame* whole = map.submap(index).Dense(f.frame);
          ASSERT_NE(whole, nullptr);
          for (const auto& [u, v] : {std::pair{10, 20}, {128, 96}, {250, 190}}) {
            const Eigen::Vector2d p = f.camera.Project(kf->camera.Unproject(Eigen::Vector2d(u, v), 1.0));
            EXPECT_EQ(kf->depth.at(u, v), whole->depth.at(static_cast<int>(std::floor(p.x() + 0.5)),
                                                           static_cast<int>(std::floor(p.y() + 0.5))));
          }
        } else {
          EXPECT_EQ(kf->depth.width, 320);
        }
        (server == &small ? bytes_small : bytes_full) += MessageBytes(m);
        server->Submit(std::move(m));
      });
      pipeline.Run();
      server->FinishAgent(s->name());
    }
    server->Finish();
  }
  EXPECT_LT(bytes_small, bytes_full);
  ASSERT_GT(full.report().accepted_inter, 0);
  EXPECT_EQ(small.report().accepted_inter, full.report().accepted_inter);
  EXPECT_EQ(small.report().components.size(), full.report().components.size());
  std::map<std::pair<int, int>, double> violation;
  for (const LoopRecord& l : full.report().loops)
    if (l.free_space_violation >= 0) violation[{l.query_submap, l.candidate_submap}] = l.free_space_violation;
  int compared = 0;
  for (const LoopRecord& l : small.report().loops) {
    auto it = violation.find({l.query_submap, l.candidate_submap});
    if (l.free_space_violation < 0 || it == violation.end()) continue;
    EXPECT_NEAR(l.free_space_violation, it->second, 0.02);
    ++compared;
  }
  EXPECT_GT(compared, 0);
  for (const auto& s : seqs) {
    const AgentMap& x = full.agent_map(s->name());
    const AgentMap& y = small.agent_map(s->name());
    ASSERT_EQ(x.NumSubmaps(), y.NumSubmaps());
    for (int i = 0; i < x.NumSubmaps(); ++i)
      EXPECT_LT((x.WorldFromSubmap(i).translation - y.WorldFromSubmap(i).translation).norm(), 1e-9);
  }
}

TEST(MapServer, BadOptionsAndUnknownAgents) {
  MapServerOptions o;
  try {
    ParseMergeStrategy("glue");
    ADD_FAILURE() << "no error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("--merge"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("glue"), std::string::npos) << e.what();
  }
  o.merge = MergeStrategy::kJoint;  // needs a joint predictor
  try {
    MapServer server(o);
    ADD_FAILURE() << "no error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("--merge joint"), std::string::npos) << e.what();
  }
  MapServer server(MapServerOptions{});
  server.RegisterAgent("a");
  EXPECT_THROW(server.RegisterAgent("a"), Error);
  server.Finish();
  EXPECT_THROW(server.agent_map("nobody"), Error);
}

}  // namespace
}  // namespace magist3r
