// Voxel-grid downsampling of point clouds: one point per occupied voxel, the
// centroid of the voxel's points (colours and confidences averaged).
#pragma once

#include <cstddef>

#include "magist3r/geometry/point_cloud.h"

namespace magist3r {

// `voxel_size` > 0 in the cloud's units. Non-finite points are dropped. The
// output order is deterministic (sorted by voxel key).
PointCloud VoxelDownsample(const PointCloud& cloud, double voxel_size);

// Downsamples so that at most `max_points` remain: starts at `initial_voxel`
// and grows the voxel (by sqrt(count / budget), at least 1.1x) until the
// budget holds. Returns the cloud and
// writes the voxel size used to `used_voxel` (if not null).
PointCloud VoxelDownsampleToBudget(const PointCloud& cloud, double initial_voxel,
                                   std::size_t max_points, double* used_voxel = nullptr);

}  // namespace magist3r
