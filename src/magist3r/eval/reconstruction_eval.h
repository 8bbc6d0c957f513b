// Reconstruction metrics between an estimated and a ground-truth point cloud
// (both in the ground-truth frame, i.e. after the trajectory alignment):
//   accuracy      mean distance from each estimated point to the nearest GT point
//   completeness  mean distance from each GT point to the nearest estimated point
//   completion ratio  fraction of GT points with a neighbour closer than
//                     completion_threshold (5 cm)
//   precision / recall / F-score at fscore_threshold (2 cm): fraction of
//     estimated (precision) and GT (recall) points within the threshold,
//     F = 2 P R / (P + R).
// Distances in metres; reports convert to cm.
#pragma once

#include <memory>
#include <vector>

#include <Eigen/Core>

#include "magist3r/geometry/point_cloud.h"
#include "magist3r/geometry/sim3d.h"

namespace magist3r {

// Exact nearest neighbours in 3D (nanoflann KD-tree). Keeps its own copy of
// the points.
class PointKdTree {
 public:
  explicit PointKdTree(std::vector<Eigen::Vector3f> points);
  ~PointKdTree();
  PointKdTree(const PointKdTree&) = delete;
  PointKdTree& operator=(const PointKdTree&) = delete;

  std::size_t size() const;
  // Index of the nearest point and its distance (not squared). The tree must
  // not be empty.
  std::pair<std::size_t, double> Nearest(const Eigen::Vector3f& query) const;
  // Distance from point i of the tree to its nearest other point (infinity
  // with fewer than two points).
  double NearestOtherDistance(std::size_t i) const;
  // Distance to the nearest point for every query, on up to num_threads
  // threads (<= 0: all cores).
  std::vector<double> NearestDistances(const std::vector<Eigen::Vector3f>& queries,
                                       int num_threads = 0) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

struct ReconstructionOptions {
  // Completion ratio threshold, metres (> 0).
  double completion_threshold = 0.05;
  // Precision / recall / F-score threshold, metres (> 0).
  double fscore_threshold = 0.02;
  // Threads for the nearest-neighbour queries (<= 0: all cores).
  int num_threads = 0;

  void Check() const;
};

struct ReconstructionMetrics {
  double accuracy = 0, accuracy_median = 0;          // metres
  double completeness = 0, completeness_median = 0;  // metres
  double completion_ratio = 0;                       // [0, 1]
  double precision = 0, recall = 0, fscore = 0;      // [0, 1]
  std::size_t num_est_points = 0, num_gt_points = 0;
  double completion_threshold = 0, fscore_threshold = 0;
};

// Non-finite points are ignored. Throws magist3r::Error if either cloud has no
// finite point (naming which).
ReconstructionMetrics EvaluateReconstruction(const std::vector<Eigen::Vector3f>& est,
                                             const std::vector<Eigen::Vector3f>& gt,
                                             const ReconstructionOptions& options = {});

// The points of `cloud` mapped by `gt_from_est`.
std::vector<Eigen::Vector3f> TransformPoints(const Sim3d& gt_from_est,
                                             const std::vector<Eigen::Vector3f>& points);

}  // namespace magist3r
