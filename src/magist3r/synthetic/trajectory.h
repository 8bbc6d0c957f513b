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
// Meetings (view_overlap > 0). Instead of the shared tour, the walks are made
// so that a chosen share of every agent's frames is co-visible with a frame of
// another agent (covisibility.h defines co-visible). Agents are walked in
// order; every agent after the first picks a stretch of an earlier agent's
// walk (its partner's) near its home (by the planned way there), walks there
// and follows the stretch in the same direction, looking where the partner
// looked there (plus a third of its own looking around), then wanders through
// its home rooms (and back towards its start with return_to_start). Stretches
// are chosen so that the partner's followed frames come near the target: an
// agent followed enough is best followed where others already follow it.
// When the way and the stretch do not fit in the agent's frames, the agent
// starts on that way instead of at home (short walks: it may start outside
// its home rooms). Each agent follows one earlier agent, so the co-visibility
// graph is a tree by construction, plus what the agents see of each other by
// chance.
// The generator measures the co-visibility of all agents from the ground
// truth, lengthens or shortens each agent's stretch by the ratio of target to
// achieved share, and generates again, up to max_attempts times (an attempt no
// better than the best so far, or one whose walk got stuck, also draws the
// walks anew); it keeps the first attempt whose graph is connected with every
// agent's share within view_overlap_tolerance of the target, else the best
// one (connected first, then the smallest largest deviation). Every attempt
// is a function of the seed. A disconnected graph at the end is an error,
// unless allow_disconnected. The control is coarse: the generator can add
// co-visibility, not take away what agents see of each other by chance, and
// agents that meet see more of each other's places than the stretch they
// share, so achieved shares tend to lie above the target (in one room or an
// open office well above). `overlap` is not used in this mode.
//
// Poses are `world_from_cam` (camera-to-world) with OpenCV camera axes (x
// right, y down, z forward) in the scene's z-up world frame.
#pragma once

#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "magist3r/geometry/camera.h"
#include "magist3r/geometry/rigid3d.h"
#include "magist3r/synthetic/covisibility.h"
#include "magist3r/synthetic/renderer.h"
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
  // Fraction (0-1) of each agent's walk on the route shared by all agents
  // (the tour); not used when view_overlap > 0.
  double overlap = 0.3;
  // Target share of each agent's measured frames that have a co-visible frame
  // of another agent, in [0.05, 0.95]; 0 = off (the tour of `overlap`).
  double view_overlap = 0.0;
  // How far from view_overlap an agent's achieved share may be before another
  // attempt is made, and how many attempts at most.
  double view_overlap_tolerance = 0.1;
  int max_attempts = 8;
  // Accept a co-visibility graph that is not connected (view_overlap > 0).
  bool allow_disconnected = false;
  // How co-visibility is measured (by the generator and for overlap.json).
  CovisibilityOptions covisibility;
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
  // First frame on the shared route (the tour, or the followed stretch with
  // view_overlap), -1 if none.
  int shared_from_frame = -1;
  // view_overlap: the agent whose stretch this one follows (-1: none) and the
  // frames of this agent on it, [follow_from_frame, follow_to_frame].
  int follows_agent = -1;
  int follow_from_frame = -1, follow_to_frame = -1;
};

// Throws magist3r::Error for bad options, more than 2 agents per room, or a scene
// whose rooms cannot be walked through; with view_overlap > 0 also when the
// co-visibility graph stays disconnected (unless allow_disconnected).
// Co-visibility is measured for `camera` (only its field of view and aspect
// matter; the first form uses 640x360 with a 90 degree horizontal field of
// view); `report`, if given, receives the co-visibility of the walks returned
// (measured with view_overlap > 0 only, else left alone).
std::vector<AgentTrajectory> GenerateTrajectories(const Scene& scene,
                                                  const TrajectoryOptions& options);
std::vector<AgentTrajectory> GenerateTrajectories(const Renderer& renderer,
                                                  const TrajectoryOptions& options,
                                                  const PinholeCamera& camera,
                                                  CovisibilityReport* report = nullptr);

// A camera at `position` looking along heading `yaw` (radians from +x towards
// +y), pitched up by `pitch` and rolled by `roll` (radians), as world_from_cam.
Rigid3d CameraPose(const Eigen::Vector3d& position, double yaw, double pitch, double roll);

}  // namespace magist3r::synthetic
