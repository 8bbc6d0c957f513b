// Ground-truth point cloud of a dataset: every `frame_stride`-th frame's
// ground-truth depth unprojected with the intrinsics and moved by the
// ground-truth `world_from_cam`, then voxel-downsampled (the centroid of the
// points in each voxel, accumulated frame by frame so memory stays bounded),
// the way SLAM3R's evaluation builds its reference cloud.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "magist3r/io/dataset.h"

namespace magist3r {

struct GroundTruthCloudOptions {
  // Use every k-th frame of each agent (>= 1).
  int frame_stride = 5;
  // Use every k-th pixel in x and y (>= 1).
  int pixel_stride = 2;
  // Drop depths above this, metres (0: keep all).
  double max_depth = 0;
  // Voxel edge of the downsampling, metres (> 0).
  double voxel_size = 0.01;
  // Only these agents (empty: every agent).
  std::vector<std::string> agents;

  void Check() const;
};

// All agents with depth and ground-truth poses contribute (frames without a
// pose are skipped). Throws magist3r::Error naming the dataset when no agent
// has both, or when no valid depth is found.
std::vector<Eigen::Vector3f> BuildGroundTruthCloud(const Dataset& dataset,
                                                   const GroundTruthCloudOptions& options);

// Incremental voxel-grid centroids (points only). Keys use 21 bits per axis,
// so coordinates must lie within +-2^20 voxels of the origin (others are
// clamped to the border voxel).
class VoxelCentroids {
 public:
  explicit VoxelCentroids(double voxel_size);
  ~VoxelCentroids();
  VoxelCentroids(const VoxelCentroids&) = delete;
  VoxelCentroids& operator=(const VoxelCentroids&) = delete;
  void Add(const Eigen::Vector3d& p);
  std::size_t size() const;
  // Centroids sorted by voxel key (deterministic).
  std::vector<Eigen::Vector3f> Centroids() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace magist3r
