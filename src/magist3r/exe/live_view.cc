#include "magist3r/exe/live_view.h"

#include <chrono>
#include <cstdio>
#include <set>
#include <thread>

#include <nlohmann/json.hpp>

#include "magist3r/exe/run_support.h"
#include "magist3r/util/check.h"
#include "magist3r/util/strings.h"
#include "magist3r/viewer/viewer_page.h"

// Last: it includes <resolv.h>, whose _res macro breaks Eigen headers parsed after it.
#include <httplib.h>

namespace magist3r::cli {

void LiveMap::Add(const SubmapMessage& m) {
  Entry e;
  for (const SubmapFrame& f : m.submap.frames) {
    e.frames.push_back(f.frame);
    e.timestamps.push_back(f.timestamp);
    e.submap_from_cam.push_back(f.submap_from_cam);
  }
  const PointCloud& c = m.submap.points;
  const std::size_t step = std::max<std::size_t>(1, (c.size() + points_per_submap_ - 1) / points_per_submap_);
  for (std::size_t i = 0; i < c.size(); i += step) {
    e.points.push_back(c.points[i]);
    e.colors.push_back(c.HasColors() ? c.colors[i] : Color3u8(200, 200, 200));
  }
  std::lock_guard<std::mutex> lock(mutex_);
  auto& list = submaps_[m.agent];
  if (std::find(agents_.begin(), agents_.end(), m.agent) == agents_.end()) agents_.push_back(m.agent);
  const int id = m.submap.id;
  if (id >= static_cast<int>(list.size())) list.resize(id + 1);
  list[id] = std::move(e);
  ++added_;
}

ViewerScene LiveMap::Snapshot(const MapServer& server, std::int64_t* version, int* submaps) const {
  ViewerScene s;
  std::lock_guard<std::mutex> lock(mutex_);
  std::int64_t published = 0;
  *submaps = 0;
  for (const std::string& agent : agents_) {
    const std::vector<Entry>& list = submaps_.at(agent);
    *submaps += static_cast<int>(list.size());
    const PublishedPoses poses = server.Poses(agent);
    published = std::max(published, poses.version);
    bool in_world = false;
    ViewerTrajectory world, apart;
    world.agent = apart.agent = agent;
    apart.component = 1;
    std::set<int> seen;
    for (std::size_t id = 0; id < list.size() && id < poses.world_from_submap.size(); ++id) {
      const Sim3d& T = poses.world_from_submap[id];
      const bool w = poses.in_world[id];
      in_world = in_world || w;
      ViewerTrajectory& t = w ? world : apart;
      const Entry& e = list[id];
      for (std::size_t f = 0; f < e.frames.size(); ++f) {
        if (!seen.insert(e.frames[f]).second) continue;  // shared with the previous submap
        const Rigid3d pose = T.TransformPose(e.submap_from_cam[f]);
        t.timestamps.push_back(e.timestamps[f]);
        t.positions.push_back(pose.translation.cast<float>());
        t.rotations.push_back(pose.rotation.cast<float>());
      }
      if (!w) continue;
      for (std::size_t i = 0; i < e.points.size(); ++i) {
        s.points.push_back((T * e.points[i].cast<double>()).cast<float>());
        s.colors.push_back(e.colors[i]);
      }
    }
    s.agents.push_back(agent);
    s.in_world.push_back(in_world);
    if (!world.positions.empty()) s.trajectories.push_back(std::move(world));
    if (!apart.positions.empty()) s.trajectories.push_back(std::move(apart));
  }
  s.total_points = s.points.size();
  *version = published * 1000003 + added_;
  return s;
}

struct LiveViewServer::Impl {
  const LiveMap& map;
  const MapServer& server;
  httplib::Server http;
  std::thread thread;
  int port = 0;
  std::mutex mutex;
  std::int64_t version = -1;
  std::string scene_json, points;
  std::string page, three;

  Impl(const LiveMap& m, const MapServer& s) : map(m), server(s) {}
  void Refresh() {
    std::int64_t v = 0;
    int submaps = 0;
    const ViewerScene scene = map.Snapshot(server, &v, &submaps);
    if (v == version) return;
    nlohmann::json j = ViewerSceneJson(scene);
    j["live"] = true;
    j["version"] = v;
    j["submaps"] = submaps;
    scene_json = j.dump();
    points = ViewerPointsBinary(scene);
    version = v;
  }
};

LiveViewServer::LiveViewServer(const LiveMap& map, const MapServer& server, const std::string& address,
                               const std::string& option)
    : impl_(std::make_unique<Impl>(map, server)) {
  const HostPort hp = SplitHostPort(address, option, 0);
  impl_->three = ThreeJsSources();
  impl_->page = ServedViewerHtml("magist3r (live)", true);
  Impl* impl = impl_.get();
  impl->http.Get("/", [impl](const httplib::Request&, httplib::Response& res) { res.set_content(impl->page, "text/html"); });
  impl->http.Get("/three.js", [impl](const httplib::Request&, httplib::Response& res) {
    res.set_content(impl->three, "application/javascript");
  });
  // Long polling: scene.json?after=V answers once the map's version is not V
  // (or after 3 s with the same map), so the page redraws as soon as the map
  // changes without asking many times a second.
  impl->http.Get("/scene.json", [impl](const httplib::Request& req, httplib::Response& res) {
    std::int64_t after = -1;
    if (req.has_param("after")) {
      try {
        after = std::stoll(req.get_param_value("after"));
      } catch (const std::exception&) {
        res.status = 400;
        res.set_content("after: expected the version number of the map the page has", "text/plain");
        return;
      }
    }
    const auto end = std::chrono::steady_clock::now() + std::chrono::seconds(3);
    for (;;) {
      {
        std::lock_guard<std::mutex> lock(impl->mutex);
        impl->Refresh();
        if (impl->version != after || std::chrono::steady_clock::now() > end) {
          res.set_content(impl->scene_json, "application/json");
          return;
        }
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
    }
  });
  impl->http.Get("/points.bin", [impl](const httplib::Request&, httplib::Response& res) {
    std::lock_guard<std::mutex> lock(impl->mutex);
    res.set_content(impl->points, "application/octet-stream");  // the last scene.json's points
  });
  impl->port = hp.port == 0 ? impl->http.bind_to_any_port(hp.host)
                             : (impl->http.bind_to_port(hp.host, hp.port) ? hp.port : -1);
  MAGIST3R_REQUIRE(impl->port > 0, option, " ", address, ": cannot listen there (in use, or not an address of this "
                   "machine)");
  impl->thread = std::thread([impl] { impl->http.listen_after_bind(); });
}

LiveViewServer::~LiveViewServer() {
  impl_->http.stop();
  if (impl_->thread.joinable()) impl_->thread.join();
}

int LiveViewServer::port() const { return impl_->port; }

std::unique_ptr<LiveViewServer> StartLiveView(const LiveMap& map, const MapServer& server, const std::string& address,
                                              const std::string& port_file, const char* command) {
  auto live = std::make_unique<LiveViewServer>(map, server, address, "--http");
  std::printf("magist3r %s: live view on http://%s:%d/\n", command, SplitHostPort(address, "--http", 0).host.c_str(),
              live->port());
  std::fflush(stdout);
  if (!port_file.empty()) WritePortFile(port_file, live->port(), "--http-port-file");
  return live;
}

}  // namespace magist3r::cli
