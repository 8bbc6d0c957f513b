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
  std::this_thread::sleep_for(std::chrono::seconds(5));  // the page draws the empty map first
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

}  // namespace
}  // namespace magist3r::clitest
