// Co-visibility from the ground truth, and walks made for a target share of
// co-visible frames (--view-overlap).
#include "magist3r/synthetic/covisibility.h"

#include <cmath>
#include <filesystem>
#include <fstream>
#include <numeric>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "magist3r/synthetic/scene.h"
#include "magist3r/synthetic/simulate.h"
#include "magist3r/synthetic/trajectory.h"
#include "magist3r/util/check.h"

namespace fs = std::filesystem;

namespace magist3r::synthetic {
namespace {

const PinholeCamera kCamera = PinholeCamera::FromFov(64, 36, M_PI / 2);

std::vector<std::vector<Rigid3d>> Poses(const std::vector<AgentTrajectory>& t) {
  std::vector<std::vector<Rigid3d>> p;
  for (const auto& a : t) p.push_back(a.world_from_cam);
  return p;
}

// Look-alike rooms told apart from the ground truth: two agents at the same
// place of the two copies, looking along the wall between the rooms, see the
// same thing (a link there cannot be refused: not distinguishable); looking
// at that wall, one sees the door into the other room where the other sees
// a solid wall (distinguishable). The shift chosen is the copy's offset.
TEST(Covisibility, LookAlikeRoomsAreToldApartOnlyWhereTheirViewsDiffer) {
  SceneOptions so;
  so.num_rooms = 2;
  so.corridors = false;
  so.look_alike = true;
  so.seed = 3;
  const Scene scene = GenerateScene(so);
  const Renderer renderer(scene);
  int copy = -1;
  for (int r = 0; r < static_cast<int>(scene.regions.size()); ++r)
    if (scene.regions[r].look_alike_of >= 0) copy = r;
  ASSERT_GE(copy, 0);
  const Region& a = scene.regions[scene.regions[copy].look_alike_of];
  const Region& b = scene.regions[copy];
  const Eigen::Vector2d d = b.box.min() - a.box.min();
  const Eigen::Vector3d offset(d.x(), d.y(), 0);
  ASSERT_GT(d.norm(), 1.0);
  // The door is on the wall between the rooms, across the direction of d.
  ASSERT_EQ(scene.doors.size(), 1u);
  const Eigen::Vector2d door = 0.5 * (scene.doors[0].a + scene.doors[0].b);
  const double towards = std::atan2(d.y(), d.x());  // from room a towards room b
  const double along = towards + M_PI / 2;
  // Standing 1.6 m from the door inside room a (and the same place in b).
  const Eigen::Vector2d in_a = door - 1.6 * d.normalized();
  auto pose = [](const Eigen::Vector2d& c, double yaw) {
    return CameraPose(Eigen::Vector3d(c.x(), c.y(), 1.4), yaw, -0.05, 0.0);
  };
  CovisibilityOptions o;
  o.frame_stride = 1;
  LookAlikeOptions lo;
  const std::vector<Eigen::Vector3d> offsets{offset};
  auto contrast = [&](double yaw_a, double yaw_b) {
    const std::vector<std::vector<Rigid3d>> poses = {{pose(in_a, yaw_a)}, {pose(in_a + d, yaw_b)}};
    const auto c = ComputeLookAlikeContrast(renderer, kCamera, poses, offsets, o, lo);
    EXPECT_EQ(c.size(), 1u);
    return c.empty() ? LookAlikeContrast{} : c[0];
  };
  // Both look along the wall (away from the door's side of the room is the
  // same in both copies, furniture included).
  const LookAlikeContrast same = contrast(along, along);
  EXPECT_GT(same.agree, 200);
  EXPECT_NEAR((same.shift + offset).norm(), 0.0, 1e-9) << "agent_1's world moved onto room a";
  EXPECT_LT(same.contradiction, 0.02);
  EXPECT_LT(same.worst_view, lo.min_view_share);
  EXPECT_FALSE(same.distinguishable) << same.contradiction << " " << same.worst_view;
  // Both look at the wall between the rooms: agent_0 through the door into
  // room b, agent_1 at room b's far wall, solid where a's door is.
  const LookAlikeContrast door_view = contrast(towards, towards);
  EXPECT_GT(door_view.agree, 100);
  EXPECT_GT(door_view.worst_view, lo.min_view_share);
  EXPECT_TRUE(door_view.distinguishable) << door_view.contradiction << " " << door_view.worst_view;
  // No look-alike rooms: nothing to report.
  EXPECT_TRUE(ComputeLookAlikeContrast(renderer, kCamera, {{pose(in_a, along)}, {pose(in_a, along)}}, {}, o, lo)
                  .empty());
  lo.min_view_share = 0;
  EXPECT_THROW(ComputeLookAlikeContrast(renderer, kCamera, {{pose(in_a, along)}}, offsets, o, lo), Error);
}

// Constructed views in a two-room apartment: the same view is co-visible, the
// opposite view and a view of the other room (through a wall) are not.
TEST(Covisibility, DefinitionOnConstructedViews) {
  SceneOptions so;
  so.num_rooms = 2;
  so.corridors = false;
  so.furniture_per_room = 0;
  so.seed = 3;
  const Scene scene = GenerateScene(so);
  const Renderer renderer(scene);
  const std::vector<int> rooms = scene.RoomRegions();
  ASSERT_EQ(rooms.size(), 2u);
  const Eigen::Vector2d c0 = scene.regions[rooms[0]].box.center(), c1 = scene.regions[rooms[1]].box.center();
  const double towards = std::atan2(c1.y() - c0.y(), c1.x() - c0.x());
  auto pose = [](const Eigen::Vector2d& c, double yaw) {
    return CameraPose(Eigen::Vector3d(c.x(), c.y(), 1.5), yaw, -0.1, 0.0);
  };
  CovisibilityOptions o;
  o.frame_stride = 1;
  // agent 0: in room 0 looking away from room 1; agent 1: the same view,
  // slightly moved; agent 2: the opposite view; agent 3: room 1, the same
  // direction as agent 0 (the wall between them hides agent 0's view).
  const double away = towards + M_PI;
  const Eigen::Vector2d side(-std::sin(away), std::cos(away));
  const std::vector<std::vector<Rigid3d>> poses = {
      {pose(c0, away)},
      {pose(c0 + 0.2 * side, away + 0.1)},
      {pose(c0, towards)},
      {pose(c1, away)},
  };
  const CovisibilityReport r = ComputeCovisibility(renderer, kCamera, poses, o);
  ASSERT_EQ(r.num_agents, 4);
  EXPECT_EQ(r.frames, (std::vector<int>{1, 1, 1, 1}));
  EXPECT_EQ(r.pairs[0][1], 1);
  EXPECT_EQ(r.pairs[1][0], 1);
  EXPECT_EQ(r.pairs[0][2], 0);
  EXPECT_EQ(r.pairs[0][3], 0);
  EXPECT_EQ(r.pairs[1][3], 0);
  EXPECT_DOUBLE_EQ(r.share[0], 1.0);
  EXPECT_DOUBLE_EQ(r.pair_share[0][1], 1.0);
  EXPECT_DOUBLE_EQ(r.pair_share[0][2], 0.0);
  EXPECT_DOUBLE_EQ(r.share[3], 0.0);
  EXPECT_EQ(r.edges, (std::vector<std::pair<int, int>>{{0, 1}}));
  EXPECT_FALSE(r.connected);
  EXPECT_EQ(r.linked_to_first, (std::vector<int>{0, 1}));
  EXPECT_EQ(r.component[0], r.component[1]);
  EXPECT_NE(r.component[0], r.component[2]);
  EXPECT_NE(r.component[2], r.component[3]);
  // Deterministic.
  EXPECT_EQ(ComputeCovisibility(renderer, kCamera, poses, o).pairs, r.pairs);
  // Bad options name the field.
  o.min_overlap = 0;
  try {
    ComputeCovisibility(renderer, kCamera, poses, o);
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("min_overlap"), std::string::npos) << e.what();
  }
}

TEST(ViewOverlap, CheckNamesTheBadField) {
  TrajectoryOptions t;
  for (double bad : {-0.1, 0.01, 0.99, 2.0}) {
    t.view_overlap = bad;
    try {
      t.Check();
      FAIL() << bad;
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find("view_overlap"), std::string::npos) << e.what();
    }
  }
  t.view_overlap = 0.4;
  EXPECT_NO_THROW(t.Check());
  t.max_attempts = 0;
  EXPECT_THROW(t.Check(), Error);
}

struct Case {
  const char* type;
  int rooms, agents;
  double target;
  std::uint64_t seed;
};

// Walks with a view-overlap target: the co-visibility graph is connected and
// every agent's share is in the band the generator achieves. The band is
// wider above the target than below: agents that meet in short walks start
// near each other and see more of each other's places than the stretch they
// share (see docs/benchmarks.md); below, no agent may fall far short.
// Without the target (the tour) the same apartment leaves agents apart, so
// the test can fail.
void CheckMeetings(const Case& c) {
  SCOPED_TRACE(c.type);
  SceneOptions so;
  so.type = c.type;
  so.num_rooms = c.rooms;
  so.seed = c.seed;
  const Scene scene = GenerateScene(so);
  const Renderer renderer(scene);
  TrajectoryOptions to;
  to.num_agents = c.agents;
  to.num_frames = 300;
  to.seed = c.seed;
  to.view_overlap = c.target;
  CovisibilityReport r;
  const auto trajs = GenerateTrajectories(renderer, to, kCamera, &r);
  ASSERT_EQ(static_cast<int>(trajs.size()), c.agents);
  EXPECT_TRUE(r.connected);
  EXPECT_EQ(static_cast<int>(r.linked_to_first.size()), c.agents);
  double mean = 0;
  for (int a = 0; a < c.agents; ++a) {
    EXPECT_GE(r.share[a], c.target - 0.25) << "agent " << a;
    EXPECT_LE(r.share[a], std::min(1.0, c.target + 0.6)) << "agent " << a;
    mean += r.share[a] / c.agents;
    if (a > 0) EXPECT_GE(trajs[a].follows_agent, 0) << "agent " << a;
  }
  EXPECT_GE(mean, c.target - 0.1);
  EXPECT_LE(mean, c.target + 0.35);
  // The report is what the walks give.
  const CovisibilityReport again = ComputeCovisibility(renderer, kCamera, Poses(trajs), to.covisibility);
  EXPECT_EQ(again.share, r.share);
  // Deterministic from the seed.
  EXPECT_EQ(GenerateTrajectories(renderer, to, kCamera)[c.agents - 1].world_from_cam.back().translation,
            trajs.back().world_from_cam.back().translation);
}

TEST(ViewOverlap, FourAgentApartmentMeets) {
  CheckMeetings({"apartment", 4, 4, 0.4, 5});
  // The tour alone (the old walks) leaves them apart here.
  SceneOptions so;
  so.num_rooms = 4;
  so.seed = 5;
  const Scene scene = GenerateScene(so);
  const Renderer renderer(scene);
  TrajectoryOptions to;
  to.num_agents = 4;
  to.num_frames = 300;
  to.seed = 5;
  to.overlap = 0.6;
  const auto tour = GenerateTrajectories(renderer, to, kCamera);
  EXPECT_FALSE(ComputeCovisibility(renderer, kCamera, Poses(tour), to.covisibility).connected);
}

TEST(ViewOverlap, EightAgentOfficeMeets) { CheckMeetings({"office", 4, 8, 0.6, 5}); }

TEST(ViewOverlap, DisconnectedIsAnErrorUnlessAllowed) {
  // One agent in each of 4 rooms, walks of 1 s: too short to meet.
  SceneOptions so;
  so.num_rooms = 4;
  so.seed = 2;
  const Scene scene = GenerateScene(so);
  const Renderer renderer(scene);
  TrajectoryOptions to;
  to.num_agents = 4;
  to.num_frames = 30;
  to.seed = 2;
  to.view_overlap = 0.3;
  to.max_attempts = 2;
  try {
    GenerateTrajectories(renderer, to, kCamera);
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("--allow-disconnected"), std::string::npos) << e.what();
  }
  to.allow_disconnected = true;
  CovisibilityReport r;
  EXPECT_NO_THROW(GenerateTrajectories(renderer, to, kCamera, &r));
  EXPECT_FALSE(r.connected);
}

// overlap.json carries the co-visibility.
TEST(ViewOverlap, OverlapJsonHasTheCovisibility) {
  SimulateOptions o;
  o.scene.num_rooms = 2;
  o.scene.seed = 1;
  o.trajectory.num_agents = 2;
  o.trajectory.num_frames = 120;
  o.trajectory.seed = 1;
  o.trajectory.view_overlap = 0.4;
  o.width = 48;
  o.height = 27;
  o.gt_frame_stride = 20;
  o.progress = false;
  o.render.num_threads = 1;
  const fs::path d = fs::path(::testing::TempDir()) / "magist3r_covis_json";
  fs::remove_all(d);
  const SimulateSummary s = SimulateDataset(o, d.string());
  std::ifstream in(d / "overlap.json");
  const nlohmann::json j = nlohmann::json::parse(in);
  ASSERT_TRUE(j.contains("covisibility"));
  const nlohmann::json& c = j["covisibility"];
  EXPECT_EQ(c["frame_stride"], 5);
  EXPECT_DOUBLE_EQ(c["target_share"].get<double>(), 0.4);
  EXPECT_EQ(c["agents"], nlohmann::json::array({"agent_0", "agent_1"}));
  EXPECT_EQ(c["frames"], nlohmann::json::array({24, 24}));
  ASSERT_EQ(c["share"].size(), 2u);
  ASSERT_EQ(c["pair_frames"].size(), 2u);
  ASSERT_EQ(c["pair_frames"][0].size(), 2u);
  EXPECT_EQ(c["pair_frames"][0][1], c["pair_frames"][1][0]);
  EXPECT_EQ(c["pair_frames"][0][0], 0);
  EXPECT_GT(c["pair_frames"][0][1].get<long long>(), 0);
  ASSERT_EQ(c["pair_share"].size(), 2u);
  // With two agents, an agent's share is its share with the other.
  EXPECT_DOUBLE_EQ(c["pair_share"][0][1].get<double>(), c["share"][0].get<double>());
  EXPECT_DOUBLE_EQ(c["share"][1].get<double>(), s.covisibility.share[1]);
  EXPECT_EQ(c["graph"]["edges"], nlohmann::json::parse(R"([["agent_0", "agent_1"]])"));
  EXPECT_EQ(c["graph"]["connected"], true);
  EXPECT_EQ(c["graph"]["linked_to_first"], nlohmann::json::array({"agent_0", "agent_1"}));
  EXPECT_EQ(c["graph"]["component"], nlohmann::json::array({0, 0}));
  EXPECT_TRUE(c["definition"].is_string());
  // scene.json records who follows whom.
  std::ifstream sin(d / "scene.json");
  const nlohmann::json scene = nlohmann::json::parse(sin);
  EXPECT_EQ(scene["description"]["agents"][1]["follows"]["agent"], "agent_0");
  EXPECT_EQ(scene["parameters"]["trajectory"]["view_overlap"], 0.4);
  fs::remove_all(d);
}

}  // namespace
}  // namespace magist3r::synthetic
