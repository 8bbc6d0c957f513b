// The 3D viewer in a real browser (headless Chromium, WebGL on SwiftShader):
// the page served by `magist3r view` and the one inside report.html (from
// file://, no server) draw the run: the test reads what the page says it drew
// and checks that the screenshot has map pixels where the map is.
#include <signal.h>

#include <algorithm>
#include <chrono>
#include <filesystem>
#include <thread>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include "magist3r/exe/cli_test_util.h"
#include "magist3r/io/ply.h"
#include "magist3r/io/trajectory.h"

namespace magist3r::clitest {
namespace {

std::vector<std::string> Chromium(const Scratch& dir, const std::vector<std::string>& extra) {
  // --disable-dev-shm-usage: containers often have a small /dev/shm.
  std::vector<std::string> a = {"chromium", "--headless=new", "--no-sandbox", "--disable-dev-shm-usage",
                                "--use-angle=swiftshader",
                                "--enable-unsafe-swiftshader", "--virtual-time-budget=15000", "--window-size=900,600",
                                "--user-data-dir=" + dir / "chromium-profile"};
  a.insert(a.end(), extra.begin(), extra.end());
  return a;
}

// What the page wrote into <pre id="magist3r-state">.
nlohmann::json PageState(const std::string& dom) {
  const std::string tag = "id=\"magist3r-state\">";
  const std::size_t a = dom.find(tag);
  if (a == std::string::npos) return nlohmann::json();
  const std::size_t b = dom.find("</pre>", a);
  const std::string text = dom.substr(a + tag.size(), b - a - tag.size());
  if (text.empty()) return nlohmann::json();
  return nlohmann::json::parse(text, nullptr, false);
}

// Share of the screenshot's pixels that are not the viewer's background.
double MapPixels(const std::string& png) {
  const cv::Mat im = cv::imread(png, cv::IMREAD_COLOR);
  if (im.empty()) return -1;
  int n = 0;
  for (int y = 0; y < im.rows; ++y)
    for (int x = 260; x < im.cols; ++x) {  // right of the panel
      const cv::Vec3b c = im.at<cv::Vec3b>(y, x);  // B G R; the background is (24, 20, 16)
      if (std::abs(c[0] - 24) + std::abs(c[1] - 20) + std::abs(c[2] - 16) > 60) ++n;
    }
  return static_cast<double>(n) / (im.rows * (im.cols - 260));
}

// Share of the screenshot's pixels within 40 of colour (r, g, b) (a page
// without its panel: #panel=hide).
double PixelsNear(const std::string& png, int r, int g, int b) {
  const cv::Mat im = cv::imread(png, cv::IMREAD_COLOR);
  if (im.empty()) return -1;
  int n = 0;
  for (int y = 0; y < im.rows; ++y)
    for (int x = 0; x < im.cols; ++x) {
      const cv::Vec3b c = im.at<cv::Vec3b>(y, x);
      if (std::abs(c[2] - r) + std::abs(c[1] - g) + std::abs(c[0] - b) < 40) ++n;
    }
  return static_cast<double>(n) / (im.rows * im.cols);
}

// A run folder of two agents whose 200,000 grey points say which agent they
// came from (agent_0 left of x = 0, agent_1 right of it), each agent with a
// trajectory above its half.
std::string LabelledRun(const Scratch& dir) {
  const std::filesystem::path run = dir / "labelled";
  std::filesystem::create_directories(run);
  PointCloud cloud;
  for (int i = 0; i < 200000; ++i) {
    const float u = (i % 500) / 500.0f, v = (i / 500) / 400.0f;
    cloud.points.emplace_back(2 * u - 1, v - 0.5f, 3.0f + 0.2f * std::sin(6 * u));
    cloud.colors.emplace_back(128, 128, 128);
    cloud.labels.push_back(u < 0.5f ? 0 : 1);
  }
  WritePly((run / "global.ply").string(), cloud);
  for (int a = 0; a < 2; ++a) {
    Trajectory t;
    for (int k = 0; k < 20; ++k) {
      TimedPose p;
      p.timestamp = 0.1 * k;
      p.world_from_cam.translation = Eigen::Vector3d(a == 0 ? -0.5 : 0.5, -0.3 + 0.03 * k, 2.2);
      t.push_back(p);
    }
    WriteTumTrajectory((run / ("agent_" + std::to_string(a) + ".tum")).string(), t);
  }
  const nlohmann::json j = {{"agents",
                             {{"agent_0", {{"in_world", true}, {"files", {"agent_0.tum"}}}},
                              {"agent_1", {{"in_world", true}, {"files", {"agent_1.tum"}}}}}},
                            {"point_agents", {"agent_0", "agent_1"}}};
  WriteFile((run / "run.json").string(), j.dump());
  return run.string();
}

TEST(ViewerBrowser, ColoursByAgentDetailOnRequestAndEachAgentsCurrentFrame) {
  Scratch dir("viewer_detail");
  const std::string run = LabelledRun(dir);
  BackgroundMagist3r view({"view", run, "--port", "0", "--port-file", dir / "port", "--max-points", "50000"},
                          dir / "view.log");
  ASSERT_TRUE(WaitForFile(dir / "port", 60)) << ReadFile(dir / "view.log");
  const std::string url = "http://127.0.0.1:" + ReadPortFile(dir / "port") + "/";
  const auto state_of = [&](const std::string& hash) {
    const CliResult dom = RunProgram(Chromium(dir, {"--dump-dom", url + hash}), 120);
    EXPECT_EQ(dom.code, 0) << dom.output.substr(0, 2000);
    return PageState(dom.output);
  };
  // The first 50,000 points, then one more chunk (100,000) and detail around
  // the orbit centre (points beyond the loaded ones inside a box).
  nlohmann::json s = state_of("#colors=agent&more=1&detail=1");
  ASSERT_TRUE(s.is_object() && s.value("ready", false)) << s.dump();
  EXPECT_EQ(s["point_colors"], "agent");
  EXPECT_EQ(s.value("pending", -1), 0) << s.dump();
  EXPECT_EQ(s.value("total_points", 0), 200000);
  EXPECT_EQ(s.value("prefix", 0), 150000);
  EXPECT_GT(s.value("detail_points", 0), 1000) << s.dump();
  EXPECT_EQ(s.value("points", 0), 150000 + s.value("detail_points", 0));
  ASSERT_EQ(s["agents"].size(), 2u);
  EXPECT_GT(s["agents"][0].value("points", 0), 50000) << s.dump();
  EXPECT_GT(s["agents"][1].value("points", 0), 50000) << s.dump();
  EXPECT_EQ(s.value("current_frames", 0), 2);
  // agent_1 switched off: its points go with its trajectory.
  s = state_of("#hide=agent_1");
  EXPECT_EQ(s["agents"][1].value("points", -1), 0) << s.dump();
  EXPECT_EQ(s.value("points", 0), s["agents"][0].value("points", -1));
  EXPECT_GT(s.value("points", 0), 20000);
  // Coloured by agent, the points of agent_1 are its orange (255, 127, 14);
  // in their true colour (grey) only its trajectory is.
  const CliResult shot = RunProgram(Chromium(dir, {"--screenshot=" + dir / "agent.png", url + "#colors=agent&panel=hide"}), 120);
  ASSERT_EQ(shot.code, 0) << shot.output.substr(0, 2000);
  const CliResult grey = RunProgram(Chromium(dir, {"--screenshot=" + dir / "rgb.png", url + "#panel=hide"}), 120);
  ASSERT_EQ(grey.code, 0) << grey.output.substr(0, 2000);
  const double orange = PixelsNear(dir / "agent.png", 255, 127, 14), blue = PixelsNear(dir / "agent.png", 31, 119, 180);
  EXPECT_GT(orange, 0.01) << "agent colours: orange " << orange << ", blue " << blue;
  EXPECT_GT(blue, 0.01) << "agent colours: orange " << orange << ", blue " << blue;
  EXPECT_LT(PixelsNear(dir / "rgb.png", 255, 127, 14), orange / 5);
  // A bad chunk request is answered with what is wrong.
  const CliResult bad = RunProgram(Chromium(dir, {"--dump-dom", url + "points.bin?from=x&count=10"}), 120);
  EXPECT_NE(bad.output.find("from: expected a non-negative integer"), std::string::npos) << bad.output.substr(0, 2000);
  view.Kill(SIGTERM);
  EXPECT_EQ(view.Wait(30), 0) << ReadFile(dir / "view.log");
}

TEST(ViewerBrowser, TheServedPageDrawsEveryAgentThePointsAndMapPixels) {
  Scratch dir("viewer_served");
  const std::string run = (SharedRunOfTinyScene() / "run").string();
  const std::size_t points = ReadPly(run + "/global.ply").size();
  BackgroundMagist3r view({"view", run, "--port", "0", "--port-file", dir / "port"}, dir / "view.log");
  ASSERT_TRUE(WaitForFile(dir / "port", 60)) << ReadFile(dir / "view.log");
  const std::string url = "http://127.0.0.1:" + ReadPortFile(dir / "port") + "/";
  const CliResult dom = RunProgram(Chromium(dir, {"--dump-dom", url}), 120);
  ASSERT_EQ(dom.code, 0) << dom.output.substr(0, 2000);
  const nlohmann::json state = PageState(dom.output);
  ASSERT_TRUE(state.is_object()) << dom.output.substr(0, 3000);
  EXPECT_TRUE(state.value("ready", false)) << state.dump();
  EXPECT_EQ(state.value("points", 0u), points);
  ASSERT_EQ(state["agents"].size(), 2u) << state.dump();
  EXPECT_EQ(state["agents"][0]["name"], "agent_0");
  EXPECT_GE(state.value("trajectories", 0), 2);
  const CliResult shot = RunProgram(Chromium(dir, {"--screenshot=" + dir / "shot.png", url}), 120);
  ASSERT_EQ(shot.code, 0) << shot.output.substr(0, 2000);
  const double share = MapPixels(dir / "shot.png");
  EXPECT_GT(share, 0.02) << "the screenshot is (almost) empty";
  EXPECT_LT(share, 0.95) << "the screenshot has no background";
  view.Kill(SIGTERM);
  EXPECT_EQ(view.Wait(30), 0) << ReadFile(dir / "view.log");
}

TEST(ViewerBrowser, TheReportOpensFromFileWithTheMapIn3DAndTheGlbExports) {
  Scratch dir("viewer_report");
  std::filesystem::copy(SharedRunOfTinyScene(), dir.path(), std::filesystem::copy_options::recursive);
  const CliResult eval = RunMagist3r({"eval", "--gt", dir / "scene", "--est", dir / "run"});
  ASSERT_EQ(eval.code, 0) << eval.output;
  const CliResult dom = RunProgram(Chromium(dir, {"--dump-dom", "file://" + dir / "run/report.html"}), 120);
  ASSERT_EQ(dom.code, 0) << dom.output.substr(0, 2000);
  const nlohmann::json state = PageState(dom.output);
  ASSERT_TRUE(state.is_object()) << dom.output.substr(0, 3000);
  EXPECT_TRUE(state.value("ready", false)) << state.dump();
  EXPECT_GT(state.value("points", 0), 100);
  EXPECT_EQ(state["agents"].size(), 2u);
  // The GLB of the same run, read by an independent parser.
  const CliResult glb = RunMagist3r({"view", dir / "run", "--export-glb", dir / "map.glb"});
  ASSERT_EQ(glb.code, 0) << glb.output;
  const CliResult info = RunProgram({"assimp", "info", dir / "map.glb"}, 60);
  ASSERT_EQ(info.code, 0) << info.output;
  EXPECT_NE(info.output.find("(points): ["), std::string::npos) << info.output;
  EXPECT_NE(info.output.find("agent_0 cameras"), std::string::npos) << info.output;
  // A folder that is no run is named.
  const CliResult bad = RunMagist3r({"view", dir / "scene"});
  EXPECT_NE(bad.code, 0);
  EXPECT_NE(bad.output.find("run.json"), std::string::npos) << bad.output;
}

// The live page, opened before any agent connects, follows the map server
// as an agent's submaps arrive: one page load sees 0 submaps first and the
// agent's submaps later. Chromium's virtual time stands still while the
// page's long poll waits (real time) for the map to change, so a small
// budget covers the agent's whole run. The server waits for two agents, so it
// stays up while the page looks.
TEST(ViewerBrowser, TheLivePageFollowsTheServerAsSubmapsArrive) {
  Scratch dir("viewer_live");
  CopyTinyScene(dir / "scene");
  BackgroundMagist3r server({"server", "--listen", "127.0.0.1:0", "--port-file", dir / "port", "--store", dir / "m.db",
                             "--out", dir / "out", "--agents", "2", "--http", "127.0.0.1:0", "--http-port-file",
                             dir / "http", "--quiet"},
                            dir / "server.log");
  ASSERT_TRUE(WaitForFile(dir / "port", 60) && WaitForFile(dir / "http", 60)) << ReadFile(dir / "server.log");
  const std::string url = "http://127.0.0.1:" + ReadPortFile(dir / "http") + "/";
  std::vector<std::string> args = Chromium(dir, {"--dump-dom", url});
  *std::find(args.begin(), args.end(), "--virtual-time-budget=15000") = "--virtual-time-budget=4000";
  BackgroundProcess page(args, dir / "dom.html");
  // The page draws the empty map first: Chromium needs a few seconds to start, more on a loaded
  // machine (5 s was too few beside the suite's training tests).
  std::this_thread::sleep_for(std::chrono::seconds(15));
  const CliResult agent = RunMagist3r({"agent", "--server", "127.0.0.1:" + ReadPortFile(dir / "port"),
                                       "--dataset", dir / "scene", "--agent", "agent_0", "--stride", "1", "--window",
                                       "6", "--overlap", "2", "--width", "64", "--quiet"},
                                      120);
  ASSERT_EQ(agent.code, 0) << agent.output;
  ASSERT_EQ(page.Wait(120), 0) << ReadFile(dir / "dom.html").substr(0, 2000);
  const nlohmann::json state = PageState(ReadFile(dir / "dom.html"));
  ASSERT_TRUE(state.is_object()) << ReadFile(dir / "dom.html").substr(0, 3000);
  EXPECT_TRUE(state.value("live", false));
  EXPECT_EQ(state.value("first_submaps", -1), 0) << state.dump();
  EXPECT_GT(state.value("submaps", 0), 0) << state.dump();
  EXPECT_GE(state.value("updates", 0), 2) << state.dump();
  EXPECT_GT(state.value("points", 0), 0) << state.dump();
  // The second agent never comes: SIGTERM, and the server writes what it has.
  server.Kill(SIGTERM);
  EXPECT_EQ(server.Wait(60), 0) << ReadFile(dir / "server.log");
  EXPECT_TRUE(std::filesystem::exists(dir / "out/global.ply"));
}

// Two agents that meet: the live page shows the loops the server verified
// between them and both agents' points once they are linked.
TEST(ViewerBrowser, TheLivePageShowsTheLoopsAndBothAgentsOnceTheyLink) {
  Scratch dir("viewer_live_loops");
  const CliResult sim = SimulateMeetingScene(dir / "scene", 1, 2, 200);
  ASSERT_EQ(sim.code, 0) << sim.output;
  // Three agents expected: the server stays up after the two have finished.
  BackgroundMagist3r server({"server", "--listen", "127.0.0.1:0", "--port-file", dir / "port", "--store", dir / "m.db",
                             "--out", dir / "out", "--agents", "3", "--world-agent", "agent_0", "--http", "127.0.0.1:0",
                             "--http-port-file", dir / "http", "--quiet"},
                            dir / "server.log");
  ASSERT_TRUE(WaitForFile(dir / "port", 60) && WaitForFile(dir / "http", 60)) << ReadFile(dir / "server.log");
  std::vector<std::unique_ptr<BackgroundMagist3r>> agents;
  for (const char* name : {"agent_0", "agent_1"})
    agents.push_back(std::make_unique<BackgroundMagist3r>(
        std::vector<std::string>{"agent", "--server", "127.0.0.1:" + ReadPortFile(dir / "port"), "--dataset",
                                 dir / "scene", "--agent", name, "--sim-preset", "mild", "--stride", "2", "--width",
                                 "256", "--quiet"},
        dir / (std::string(name) + ".log")));
  for (int i = 0; i < 2; ++i) ASSERT_EQ(agents[i]->Wait(180), 0) << ReadFile(dir / ("agent_" + std::to_string(i) + ".log"));
  const std::string url = "http://127.0.0.1:" + ReadPortFile(dir / "http") + "/";
  // The map no longer changes: each long poll waits 3 s of real time for
  // 0.5 s of virtual time, so a small budget ends the page soon.
  std::vector<std::string> args = Chromium(dir, {"--dump-dom", url});
  *std::find(args.begin(), args.end(), "--virtual-time-budget=15000") = "--virtual-time-budget=3000";
  const CliResult dom = RunProgram(args, 120);
  ASSERT_EQ(dom.code, 0) << dom.output.substr(0, 2000);
  const nlohmann::json state = PageState(dom.output);
  ASSERT_TRUE(state.is_object()) << dom.output.substr(0, 3000);
  EXPECT_TRUE(state.value("live", false));
  EXPECT_EQ(state.value("pending", -1), 0) << state.dump();
  EXPECT_GT(state["loops"].value("accepted", 0), 0) << state.dump();
  ASSERT_EQ(state["agents"].size(), 2u) << state.dump();
  for (int i = 0; i < 2; ++i) {
    EXPECT_TRUE(state["agents"][i].value("in_world", false)) << state.dump();
    EXPECT_GT(state["agents"][i].value("points", 0), 0) << state.dump();
  }
  EXPECT_EQ(state.value("current_frames", 0), 2) << state.dump();
  server.Kill(SIGTERM);
  EXPECT_EQ(server.Wait(60), 0) << ReadFile(dir / "server.log");
}

}  // namespace
}  // namespace magist3r::clitest
