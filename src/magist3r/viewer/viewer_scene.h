// What the 3D viewer shows of a finished run, read from its folder: the
// global point cloud (global.ply, thinned to a budget), every agent's
// trajectories (<agent>.tum in the world frame, <agent>.componentK.tum for
// parts never linked), the loops the map server examined (accepted and
// refused) between their keyframes (run.json's server.keyframe_positions).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <nlohmann/json_fwd.hpp>

#include "magist3r/geometry/point_cloud.h"

namespace magist3r {

struct ViewerTrajectory {
  std::string agent;
  int component = 0;  // 0: the world frame
  std::vector<double> timestamps;
  std::vector<Eigen::Vector3f> positions;    // camera centres
  std::vector<Eigen::Quaternionf> rotations; // world_from_cam
};

struct ViewerLoop {
  std::string query_agent, candidate_agent;
  int query_submap = 0, candidate_submap = 0;
  Eigen::Vector3f a, b;  // keyframe camera centres
  bool accepted = false;
  bool same_component = false;  // both ends in one frame (else the line means little)
};

struct ViewerScene {
  std::string run_dir;
  std::vector<std::string> agents;
  std::vector<bool> in_world;
  std::vector<ViewerTrajectory> trajectories;
  std::vector<ViewerLoop> loops;
  std::vector<Eigen::Vector3f> points;
  std::vector<Color3u8> colors;
  std::size_t total_points = 0;  // in global.ply, before the budget
};

// Reads a run folder (magist3r run / magist3r server output). Throws
// magist3r::Error naming the folder or file that is missing or unreadable.
// `max_points`: every k-th point of global.ply so that at most this many
// remain (0: all).
ViewerScene LoadViewerScene(const std::string& run_dir, std::size_t max_points);

// Everything but the points, as the page reads it.
nlohmann::json ViewerSceneJson(const ViewerScene& scene);
// The points as the page reads them: N x 3 float32 positions, then N x 3
// uint8 colours (little endian; N is in the JSON).
std::string ViewerPointsBinary(const ViewerScene& scene);

// One colour per agent (the page and the GLB use the same).
Color3u8 AgentColor(int index);

}  // namespace magist3r
