// Test-only: a small analytic scene as an AgentSequence (a textured box room
// with two boxes inside, ray-cast in closed form), so that frontend, alignment
// and map tests do not depend on a dataset on disk. Exact ground-truth depth
// and poses; the camera walks on a circle and looks around.
#pragma once

#include <memory>
#include <optional>
#include <cstdint>
#include <string>

#include <Eigen/Core>

#include "magist3r/io/dataset.h"

namespace magist3r::testing {

struct BoxRoomOptions {
  int width = 96;
  int height = 72;
  double hfov_deg = 90.0;
  int num_frames = 60;
  // Radius of the camera's circle (m) and angle travelled over all frames (rad).
  double radius = 0.6;
  double arc = 3.0;
  // Angle (rad) on the circle where the walk starts.
  double start_angle = 0.0;
  // Frames in this list fail to read (to test skipping).
  std::vector<int> corrupt_frames;
  std::string name = "agent_0";
};

std::unique_ptr<AgentSequence> MakeBoxRoomSequence(const BoxRoomOptions& options = {});

// A ray o + t d against the axis-aligned box [lo, hi] (slab method).
struct BoxHit {
  double t = 0;       // distance along d (z-depth when d has z = 1 in the camera)
  int axis = 0;       // normal axis of the face hit
  bool high = false;  // the face at hi[axis] (else lo[axis])
};
// From outside: the entry point, if the ray enters the box at t > 0.
std::optional<BoxHit> RayEntersBox(const Eigen::Vector3d& lo, const Eigen::Vector3d& hi,
                                   const Eigen::Vector3d& o, const Eigen::Vector3d& d);
// From inside: the exit point.
BoxHit RayLeavesBox(const Eigen::Vector3d& lo, const Eigen::Vector3d& hi, const Eigen::Vector3d& o,
                    const Eigen::Vector3d& d);

// The procedural texture of the test scenes at point `p` of a face whose
// normal is axis `axis`: a colour per 20 cm checker cell, hashed with
// `material`, plus a fine sinusoidal pattern (so ORB and photometric
// odometry find structure). Writes 3 bytes of RGB.
void TestTexture(const Eigen::Vector3d& p, int axis, std::uint32_t material, std::uint8_t* rgb);

}  // namespace magist3r::testing
