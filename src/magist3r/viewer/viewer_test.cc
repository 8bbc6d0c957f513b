#include <cstdio>
#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "magist3r/io/ply.h"
#include "magist3r/io/trajectory.h"
#include "magist3r/testing/scene_fixture.h"
#include "magist3r/util/check.h"
#include "magist3r/viewer/glb_writer.h"
#include "magist3r/viewer/viewer_page.h"
#include "magist3r/viewer/viewer_scene.h"

namespace magist3r {
namespace {

// A hand-made run folder: two agents (one with a part apart), 1000 points,
// two verified loops (one accepted) and one bare candidate.
std::string FakeRun() {
  const std::string dir = e2e::TempFolder("viewer_run");
  PointCloud cloud;
  for (int i = 0; i < 1000; ++i) {
    cloud.points.emplace_back(0.01f * i, 0.5f * std::sin(0.1f * i), 2.0f);
    cloud.colors.emplace_back(static_cast<std::uint8_t>(i % 256), 100, 200);
  }
  WritePly(dir + "/global.ply", cloud);
  for (const char* name : {"agent_0.tum", "agent_1.tum", "agent_1.component1.tum"}) {
    Trajectory t;
    for (int k = 0; k < 30; ++k) {
      TimedPose p;
      p.timestamp = 0.1 * k;
      const double dz = std::string(name).find("component") != std::string::npos ? 1.0 : 0.0;
      p.world_from_cam.translation = Eigen::Vector3d(0.05 * k, name[6] == '1' ? 0.3 : 0.0, dz);
      t.push_back(p);
    }
    WriteTumTrajectory(dir + "/" + name, t);
  }
  nlohmann::json run = {
      {"agents",
       {{"agent_0", {{"in_world", true}, {"files", {"agent_0.tum"}}}},
        {"agent_1", {{"in_world", true}, {"files", {"agent_1.tum", "agent_1.component1.tum"}}}}}},
      {"server",
       {{"keyframe_positions", {{"agent_0", {{0, 0, 0, 0}, {1, 0, 0, 0}}}, {"agent_1", {{0, 0.3, 0, 0}, {1, 0.3, 0, 1}}}}},
        {"loops",
         {{{"query", {"agent_1", 0}}, {"candidate", {"agent_0", 0}}, {"verified", true}, {"in_graph", true}},
          {{"query", {"agent_1", 1}}, {"candidate", {"agent_0", 1}}, {"verified", true}, {"in_graph", false}},
          {{"query", {"agent_1", 0}}, {"candidate", {"agent_0", 1}}, {"verified", false}}}}}}};
  std::ofstream(dir + "/run.json") << run.dump();
  return dir;
}

TEST(ViewerScene, ReadsPointsTrajectoriesAndVerifiedLoopsOfARun) {
  const std::string dir = FakeRun();
  const ViewerScene s = LoadViewerScene(dir, 300);
  EXPECT_EQ(s.total_points, 1000u);
  EXPECT_LE(s.points.size(), 300u);
  EXPECT_GE(s.points.size(), 250u);
  ASSERT_EQ(s.agents.size(), 2u);
  ASSERT_EQ(s.trajectories.size(), 3u);
  EXPECT_EQ(s.trajectories[2].component, 1);
  ASSERT_EQ(s.loops.size(), 2u);  // the bare candidate is not drawn
  EXPECT_TRUE(s.loops[0].accepted);
  EXPECT_TRUE(s.loops[0].same_component);
  EXPECT_FALSE(s.loops[1].accepted);
  EXPECT_FALSE(s.loops[1].same_component);  // agent_1's submap 1 is in component 1
  EXPECT_EQ(ViewerPointsBinary(s).size(), s.points.size() * 15);
  const nlohmann::json j = ViewerSceneJson(s);
  EXPECT_EQ(j["points"].get<std::size_t>(), s.points.size());
  EXPECT_EQ(j["trajectories"][0]["poses"].size(), 30u);
  EXPECT_THROW(LoadViewerScene(dir + "/missing", 0), Error);
}

// The GLB read back by an independent parser (assimp, Debian's assimp-utils).
TEST(Glb, AStandardParserReadsThePointsAndTheCameras) {
  const std::string dir = FakeRun();
  const ViewerScene s = LoadViewerScene(dir, 0);
  const std::string glb = dir + "/map.glb";
  WriteGlb(glb, s);
  const std::string cmd = "assimp info " + glb + " 2>&1";
  FILE* p = popen(cmd.c_str(), "r");
  ASSERT_NE(p, nullptr);
  std::string out;
  char buf[4096];
  while (std::size_t n = fread(buf, 1, sizeof(buf), p)) out.append(buf, n);
  const int rc = pclose(p);
  ASSERT_EQ(rc, 0) << out;
  // 1 point mesh + (trajectory, cameras) for each of the three trajectories.
  EXPECT_NE(out.find("Meshes:             7"), std::string::npos) << out;
  // Primitives: 1000 points, and per trajectory 29 segments and 30 frusta of 8 segments.
  EXPECT_NE(out.find("Faces:              " + std::to_string(1000 + 3 * (29 + 240))), std::string::npos) << out;
  EXPECT_NE(out.find("(points): [1000 / 0 / 1000 | point]"), std::string::npos) << out;
}

TEST(ViewerPage, EmbedsThreeJsAndTheDataOrNamesTheMissingPackage) {
  const std::string dir = FakeRun();
  const ViewerScene s = LoadViewerScene(dir, 0);
  const std::string html = EmbeddedViewerHtml(s, "/*three*/", "t");
  EXPECT_NE(html.find("/*three*/"), std::string::npos);
  EXPECT_NE(html.find("magist3rView("), std::string::npos);
  EXPECT_NE(html.find("\"total_points\":1000"), std::string::npos);
  setenv("MAGIST3R_THREE_JS_DIR", (dir + "/nothing").c_str(), 1);
  try {
    ThreeJsSources();
    ADD_FAILURE() << "three.js found in an empty folder";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("libjs-three"), std::string::npos) << e.what();
  }
  unsetenv("MAGIST3R_THREE_JS_DIR");
  EXPECT_NO_THROW(ThreeJsSources());
}

}  // namespace
}  // namespace magist3r
