#include "magist3r/viewer/viewer_scene.h"

#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>

#include <nlohmann/json.hpp>

#include "magist3r/io/ply.h"
#include "magist3r/io/trajectory.h"
#include "magist3r/util/check.h"
#include "magist3r/util/strings.h"

namespace fs = std::filesystem;

namespace magist3r {

Color3u8 AgentColor(int index) {
  static const std::uint8_t kPalette[][3] = {{31, 119, 180}, {255, 127, 14}, {44, 160, 44},  {214, 39, 40},
                                             {148, 103, 189}, {140, 86, 75}, {227, 119, 194}, {127, 127, 127},
                                             {188, 189, 34}, {23, 190, 207}};
  const auto& c = kPalette[index % 10];
  return Color3u8(c[0], c[1], c[2]);
}

ViewerScene LoadViewerScene(const std::string& run_dir, std::size_t max_points) {
  ViewerScene s;
  s.run_dir = run_dir;
  std::error_code ec;
  MAGIST3R_REQUIRE(fs::is_directory(run_dir, ec), "run folder ", run_dir, ": not found (expected the --out of "
                   "magist3r run or magist3r server)");
  const fs::path run_json = fs::path(run_dir) / "run.json";
  MAGIST3R_REQUIRE(fs::is_regular_file(run_json, ec), run_json.string(), ": not found; is ", run_dir,
                   " the output folder of a run?");
  nlohmann::json run;
  try {
    std::ifstream f(run_json);
    run = nlohmann::json::parse(f);
  } catch (const std::exception& e) {
    ThrowError(run_json.string(), ": not valid JSON (", e.what(), ")");
  }
  MAGIST3R_REQUIRE(run.contains("agents") && run["agents"].is_object(), run_json.string(), ": no \"agents\" object");
  for (const auto& [name, a] : run["agents"].items()) {
    s.agents.push_back(name);
    s.in_world.push_back(a.value("in_world", false));
    if (!a.contains("files")) continue;
    for (const auto& file : a["files"]) {
      const std::string f = file.get<std::string>();
      if (f.size() < 4 || f.substr(f.size() - 4) != ".tum") continue;
      ViewerTrajectory t;
      t.agent = name;
      constexpr std::string_view kComponent = ".component";  // <agent>.componentK.tum
      const std::size_t comp = f.find(kComponent);
      if (comp != std::string::npos) t.component = std::atoi(f.c_str() + comp + kComponent.size());
      else if (f.find(".segment") != std::string::npos) t.component = -1;  // without fusion
      const Trajectory traj = ReadTumTrajectory((fs::path(run_dir) / f).string());
      for (const TimedPose& p : traj) {
        t.timestamps.push_back(p.timestamp);
        t.positions.push_back(p.world_from_cam.translation.cast<float>());
        t.rotations.push_back(p.world_from_cam.rotation.cast<float>());
      }
      s.trajectories.push_back(std::move(t));
    }
  }
  if (run.contains("server") && run["server"].contains("keyframe_positions")) {
    const auto& kp = run["server"]["keyframe_positions"];
    auto lookup = [&](const std::string& agent, int submap, Eigen::Vector3f* p, int* component) {
      if (!kp.contains(agent) || submap < 0 || submap >= static_cast<int>(kp[agent].size())) return false;
      const auto& e = kp[agent][submap];
      *p = Eigen::Vector3f(e[0].get<float>(), e[1].get<float>(), e[2].get<float>());
      *component = e[3].get<int>();
      return true;
    };
    for (const auto& l : run["server"].value("loops", nlohmann::json::array())) {
      ViewerLoop v;
      v.query_agent = l["query"][0].get<std::string>();
      v.query_submap = l["query"][1].get<int>();
      v.candidate_agent = l["candidate"][0].get<std::string>();
      v.candidate_submap = l["candidate"][1].get<int>();
      // Only loops that verification looked at in earnest (verified): a bare
      // retrieval candidate is no evidence either way.
      if (!l.value("verified", false)) continue;
      v.accepted = l.value("in_graph", false) || l.value("linked_components", false);
      int ca = 0, cb = 0;
      if (!lookup(v.query_agent, v.query_submap, &v.a, &ca) || !lookup(v.candidate_agent, v.candidate_submap, &v.b, &cb))
        continue;
      v.same_component = ca == cb;
      s.loops.push_back(v);
    }
  }
  const fs::path ply = fs::path(run_dir) / "global.ply";
  if (fs::is_regular_file(ply, ec)) {
    const PointCloud cloud = ReadPly(ply.string());
    s.total_points = cloud.size();
    const std::size_t step = max_points > 0 && cloud.size() > max_points ? (cloud.size() + max_points - 1) / max_points : 1;
    for (std::size_t i = 0; i < cloud.size(); i += step) {
      s.points.push_back(cloud.points[i]);
      s.colors.push_back(cloud.HasColors() ? cloud.colors[i] : Color3u8(200, 200, 200));
    }
  }
  return s;
}

nlohmann::json ViewerSceneJson(const ViewerScene& s) {
  nlohmann::json agents = nlohmann::json::array();
  for (std::size_t i = 0; i < s.agents.size(); ++i) {
    const Color3u8 c = AgentColor(static_cast<int>(i));
    agents.push_back({{"name", s.agents[i]}, {"in_world", static_cast<bool>(s.in_world[i])},
                      {"color", {c[0], c[1], c[2]}}});
  }
  nlohmann::json trajectories = nlohmann::json::array();
  for (const ViewerTrajectory& t : s.trajectories) {
    nlohmann::json poses = nlohmann::json::array();
    for (std::size_t i = 0; i < t.positions.size(); ++i) {
      const Eigen::Vector3f& p = t.positions[i];
      const Eigen::Quaternionf& q = t.rotations[i];
      poses.push_back({t.timestamps[i], p.x(), p.y(), p.z(), q.x(), q.y(), q.z(), q.w()});
    }
    const auto it = std::find(s.agents.begin(), s.agents.end(), t.agent);
    trajectories.push_back({{"agent", t.agent}, {"agent_index", it - s.agents.begin()},
                            {"component", t.component}, {"poses", poses}});
  }
  nlohmann::json loops = nlohmann::json::array();
  for (const ViewerLoop& l : s.loops)
    loops.push_back({{"query", {l.query_agent, l.query_submap}},
                     {"candidate", {l.candidate_agent, l.candidate_submap}},
                     {"a", {l.a.x(), l.a.y(), l.a.z()}},
                     {"b", {l.b.x(), l.b.y(), l.b.z()}},
                     {"accepted", l.accepted},
                     {"same_component", l.same_component}});
  return {{"run_dir", s.run_dir},       {"agents", agents},
          {"trajectories", trajectories}, {"loops", loops},
          {"points", s.points.size()},  {"total_points", s.total_points}};
}

std::string ViewerPointsBinary(const ViewerScene& s) {
  std::string out(s.points.size() * 15, '\0');
  char* p = out.data();
  for (const Eigen::Vector3f& v : s.points) {
    std::memcpy(p, v.data(), 12);  // x86-64 and aarch64 are little endian
    p += 12;
  }
  for (const Color3u8& c : s.colors) {
    std::memcpy(p, c.data(), 3);
    p += 3;
  }
  return out;
}

}  // namespace magist3r
