// Test-only scenes for loop detection: axis-aligned box rooms with box
// obstacles, ray-cast in closed form, whose textures are defined in each
// room's (and obstacle's) own frame, so that a translated copy of a room looks
// exactly the same: look-alike places. Plus helpers that cut a sequence into
// simulated-source submaps and give their ground-truth Sim(3) to the world.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "magist3r/frontend/simulated_source.h"
#include "magist3r/frontend/submap.h"
#include "magist3r/frontend/window.h"
#include "magist3r/geometry/sim3d.h"
#include "magist3r/io/dataset.h"
#include "magist3r/eval/loop_evaluation.h"

namespace magist3r::testing {

struct TexturedBox {
  Eigen::Vector3d lo, hi;
  // Selects the texture; equal ids look the same (in the box's own frame).
  int texture = 0;
};

// World: y down, as the frontend's box room. The camera must stay inside
// `bounds` and outside the obstacles.
struct RoomScene {
  TexturedBox bounds{{-2.5, -1.3, -2.0}, {2.5, 1.2, 2.0}, 0};
  std::vector<TexturedBox> obstacles;
};

struct RoomSequenceOptions {
  int width = 320;
  int height = 240;
  double hfov_deg = 80.0;
  std::string name = "agent_0";
  std::vector<Rigid3d> world_from_cam;  // one per frame
};

std::unique_ptr<AgentSequence> MakeRoomSequence(const RoomScene& scene, const RoomSequenceOptions& options);

// A camera walking on a circle of `radius` around `centre` (y = height),
// looking outwards with yaw = angle + yaw_offset, over `arc` radians.
std::vector<Rigid3d> CircleTrajectory(const Eigen::Vector3d& centre, double radius, double start_angle,
                                      double arc, int num_frames, double yaw_offset = 0.9);

// Cuts `seq` into windows and predicts each with the simulated source.
// Submap ids are first_id, first_id + 1, ...; only keyframes keep dense data
// (keep_window_ends: each window's first and last frame too).
std::vector<Submap> BuildSimulatedSubmaps(const AgentSequence& seq, const WindowOptions& windows,
                                          const SimulatedSourceOptions& source, int first_id = 0,
                                          int max_submaps = -1, bool keep_window_ends = false);

// Ground truth world_from_submap of a simulated submap: the window's first
// camera, with the submap's scale recovered from its keyframe depth.
Sim3d TrueWorldFromSubmap(const Submap& submap, const AgentSequence& seq);

// The keyframe's ground truth for loop evaluation (GT depth included).
LoopGroundTruthKeyframe GroundTruthKeyframe(const Submap& submap, const AgentSequence& seq);

}  // namespace magist3r::testing
