// `magist3r view RUN_DIR`: the 3D viewer of a finished run in the browser
// (served on 127.0.0.1 by cpp-httplib; three.js from Debian's libjs-three, no
// CDN), or written out: --export-glb FILE (points and cameras for standard
// glTF viewers), --html FILE (one self-contained page).
#include <atomic>
#include <chrono>
#include <cstdio>
#include <thread>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "magist3r/exe/commands.h"
#include "magist3r/exe/run_support.h"
#include "magist3r/util/check.h"
#include "magist3r/viewer/glb_writer.h"
#include "magist3r/viewer/viewer_page.h"
#include "magist3r/viewer/viewer_scene.h"

// Last: it includes <resolv.h>, whose _res macro breaks Eigen headers parsed after it.
#include <httplib.h>

namespace magist3r::cli {
namespace {

struct ViewArgs {
  std::string run_dir;
  std::string host = "127.0.0.1";
  int port = 8080;
  std::string port_file;
  std::size_t max_points = 2000000;
  std::string export_glb, html;
};

void ViewCommand(const ViewArgs& a) {
  MAGIST3R_REQUIRE(a.port >= 0 && a.port <= 65535, "--port must be in [0, 65535] (0: any free port), got ", a.port);
  const ViewerScene scene = LoadViewerScene(a.run_dir, a.max_points);
  if (!a.export_glb.empty() || !a.html.empty()) {
    if (!a.export_glb.empty()) {
      WriteGlb(a.export_glb, scene);
      std::printf("magist3r view: %s (%zu points, %zu trajectories)\n", a.export_glb.c_str(), scene.points.size(),
                  scene.trajectories.size());
    }
    if (!a.html.empty()) {
      WriteOptionFile(a.html, EmbeddedViewerHtml(scene, ThreeJsSources(), "magist3r: " + a.run_dir), "--html");
      std::printf("magist3r view: %s (open it in a browser; no server needed)\n", a.html.c_str());
    }
    return;
  }
  const std::string three = ThreeJsSources();
  const std::string page = ServedViewerHtml("magist3r: " + a.run_dir);
  const std::string scene_json = ViewerSceneJson(scene).dump();
  const std::string points = ViewerPointsBinary(scene);
  httplib::Server server;
  server.Get("/", [&](const httplib::Request&, httplib::Response& res) { res.set_content(page, "text/html"); });
  server.Get("/three.js", [&](const httplib::Request&, httplib::Response& res) {
    res.set_content(three, "application/javascript");
  });
  server.Get("/scene.json", [&](const httplib::Request&, httplib::Response& res) {
    res.set_content(scene_json, "application/json");
  });
  server.Get("/points.bin", [&](const httplib::Request&, httplib::Response& res) {
    res.set_content(points, "application/octet-stream");
  });
  const int port = a.port == 0 ? server.bind_to_any_port(a.host) : (server.bind_to_port(a.host, a.port) ? a.port : -1);
  MAGIST3R_REQUIRE(port > 0, "--host ", a.host, " --port ", a.port, ": cannot listen there (in use, or not an "
                   "address of this machine)");
  std::printf("magist3r view: %s on http://%s:%d/ (%zu of %zu points, %zu agents, %zu loops); Ctrl-C stops\n",
              a.run_dir.c_str(), a.host.c_str(), port, scene.points.size(), scene.total_points, scene.agents.size(),
              scene.loops.size());
  std::fflush(stdout);
  const std::atomic<bool>& stop = StopRequested();  // SIGINT / SIGTERM from here on
  if (!a.port_file.empty()) WritePortFile(a.port_file, port, "--port-file");
  std::thread listener([&] { server.listen_after_bind(); });
  while (!stop) std::this_thread::sleep_for(std::chrono::milliseconds(100));
  server.stop();
  listener.join();
}

}  // namespace

void AddViewCommand(CLI::App& app) {
  auto a = std::make_shared<ViewArgs>();
  auto* cmd = app.add_subcommand("view", "The 3D viewer of a finished run in the browser (or --export-glb, --html)");
  cmd->add_option("run_dir", a->run_dir, "The run's output folder (magist3r run or server --out)")->required();
  cmd->add_option("--host", a->host, "Address to serve on (loopback by default)")->capture_default_str();
  cmd->add_option("--port", a->port, "Port (0: any free port)")->capture_default_str();
  cmd->add_option("--port-file", a->port_file, "Write the port to this file once listening");
  cmd->add_option("--max-points", a->max_points, "Points sent to the browser at most (every k-th of global.ply; 0: all)")
      ->capture_default_str();
  cmd->add_option("--export-glb", a->export_glb, "Write the map (points, trajectories, cameras) as a GLB file and exit");
  cmd->add_option("--html", a->html, "Write one self-contained viewer page and exit");
  cmd->callback([a] { ViewCommand(*a); });
}

}  // namespace magist3r::cli
