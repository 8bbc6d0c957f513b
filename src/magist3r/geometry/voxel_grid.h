// Voxel-grid downsampling of point clouds: one point per occupied voxel, the
// centroid of the voxel's points (colours and confidences averaged).
#pragma once

#include <cstddef>
#include <vector>

#include "magist3r/geometry/point_cloud.h"

namespace magist3r {

// `voxel_size` > 0 in the cloud's units. Non-finite points are dropped. The
// output order is deterministic (sorted by voxel key).
PointCloud VoxelDownsample(const PointCloud& cloud, double voxel_size);

// The points whose voxel (of `voxel_size`) holds points of at least
// `min_sources` distinct sources: `sources[i]` is point i's source (e.g. its
// frame in a window), each source's points contiguous. A pixel whose depth is
// off by more than a voxel lands alone, so per-frame depth outliers of a 3R
// network do not survive as points floating in free space, while a surface
// that several frames see keeps its points. min_sources <= 1 keeps all.
PointCloud KeepSupportedPoints(const PointCloud& cloud, const std::vector<int>& sources, double voxel_size,
                               int min_sources);

// Downsamples so that at most `max_points` remain: starts at `initial_voxel`
// and grows the voxel (by sqrt(count / budget), at least 1.1x) until the
// budget holds. Returns the cloud and
// writes the voxel size used to `used_voxel` (if not null).
PointCloud VoxelDownsampleToBudget(const PointCloud& cloud, double initial_voxel,
                                   std::size_t max_points, double* used_voxel = nullptr);

}  // namespace magist3r
