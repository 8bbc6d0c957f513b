// Agent trajectories through a synthetic scene: smooth, collision-free walks
// from room to room through the doors, at about walking speed, looking around.
//
// Agent rule: every agent has "home rooms" of its own — the rooms, in
// breadth-first order over the doors, are cut into one contiguous run per
// agent — so agents start in different rooms. With more agents than rooms,
// two agents share a room (starting far apart); a room is home to at most 2
// agents, so more than 2 * rooms agents is an error.
//
// An agent first wanders through its home rooms, revisiting places; the last
// `overlap` fraction of its walk follows a closed tour through all rooms that
// every agent joins in its own home room, so the agents see the same places
// (at other times, from other directions). With overlap = 1 the agent starts
// on the tour. With `return_to_start` the walk heads back to where it began
// (a loop).
//
// Poses are `world_from_cam` (camera-to-world) with OpenCV camera axes (x
// right, y down, z forward) in the scene's z-up world frame.
#pragma once

#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "magist3r/geometry/rigid3d.h"
#include "magist3r/synthetic/scene.h"

namespace magist3r::synthetic {

struct TrajectoryOptions {
  int num_agents = 2;
  // Frames per agent.
  int num_frames = 300;
  // Frames per second of the video.
  double fps = 30.0;
  // Mean walking speed in m/s and the relative amplitude of slow changes.
  double speed = 1.0;
  double speed_variation = 0.15;
  // Fraction (0-1) of each agent's walk on the route shared by all agents.
  double overlap = 0.3;
  // Camera height above the floor (m) and its vertical bob while walking.
  double camera_height = 1.5;
  double bob_amplitude = 0.01;
  double step_frequency = 1.8;  // Hz
  // Amplitude of looking left and right around the walking direction (deg).
  double look_around_deg = 30.0;
  // Mean pitch (negative looks down), its variation, and roll amplitude (deg).
  double pitch_deg = -8.0;
  double pitch_variation_deg = 5.0;
  double roll_deg = 1.0;
  // Largest yaw rate (deg/s).
  double max_yaw_rate_deg = 90.0;
  // Smallest distance (m) from the camera centre to walls and furniture.
  double clearance = 0.3;
  // Walk back towards the start at the end (a loop).
  bool return_to_start = true;
  std::uint64_t seed = 0;

  void Check() const;  // throws magist3r::Error naming the bad field
};

struct AgentTrajectory {
  std::vector<Rigid3d> world_from_cam;  // one pose per frame
  std::vector<int> home_rooms;          // region indices the agent explores alone
  int shared_from_frame = -1;           // first frame on the shared route, -1 if none
};

// Throws magist3r::Error for bad options, more than 2 agents per room, or a scene
// whose rooms cannot be walked through.
std::vector<AgentTrajectory> GenerateTrajectories(const Scene& scene,
                                                  const TrajectoryOptions& options);

// A camera at `position` looking along heading `yaw` (radians from +x towards
// +y), pitched up by `pitch` and rolled by `roll` (radians), as world_from_cam.
Rigid3d CameraPose(const Eigen::Vector3d& position, double yaw, double pitch, double roll);

}  // namespace magist3r::synthetic
