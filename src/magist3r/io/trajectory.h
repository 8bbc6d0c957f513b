// Camera trajectories in TUM format: one pose per line,
//   timestamp tx ty tz qx qy qz qw
// camera-to-world (`world_from_cam`), '#' starts a comment. Written files
// start with a header comment saying so.
#pragma once

#include <string>
#include <vector>

#include "magist3r/geometry/rigid3d.h"

namespace magist3r {

struct TimedPose {
  double timestamp = 0;
  Rigid3d world_from_cam;
};
using Trajectory = std::vector<TimedPose>;

// Throws magist3r::Error naming the file and line of a malformed line.
Trajectory ReadTumTrajectory(const std::string& path);

// A camera-to-world 4x4 matrix as read from a dataset (Replica's traj.txt,
// ScanNet's pose/*.txt): the upper-left block must be a rotation and the last
// row 0 0 0 1; otherwise magist3r::Error names `where` and the problem.
Rigid3d WorldFromCamMatrix(const Eigen::Matrix4d& m, const std::string& where);
void WriteTumTrajectory(const std::string& path, const Trajectory& trajectory);

}  // namespace magist3r
