// Pose graphs with known truth, for tests and the solve-time benchmark: a
// trajectory that runs laps around a ring, one node per submap, chain edges
// between consecutive nodes (intra_merge) and loop edges to the same place
// on the previous lap (intra_loop), measurements with Gaussian noise and an
// information that matches it, an initial guess by dead reckoning along the
// chain with drift injected, and optionally wrong loop edges (outliers).
#pragma once

#include <cstdint>
#include <vector>

#include "magist3r/backend/pose_graph.h"
#include "magist3r/geometry/sim3d.h"

namespace magist3r {

struct SyntheticPoseGraphOptions {
  // Nodes in the chain (>= 2).
  int num_nodes = 100;
  // Nodes on one lap of the ring (>= 3); later laps pass the same places.
  int nodes_per_lap = 50;
  // Ring radius in world units (> 0).
  double radius = 10.0;
  // Every loop_every-th node from the second lap on gets a loop edge to the
  // node one lap earlier (>= 1).
  int loop_every = 5;
  // Standard deviations of the measurement noise, per tangent component
  // (>= 0): translation (world units), rotation (degrees), log scale.
  double translation_noise = 0.02;
  double rotation_noise_deg = 0.3;
  double log_scale_noise = 0.005;
  // Standard deviation of the log of the true node scales (>= 0; monocular
  // submaps each have their own scale).
  double scale_spread = 0.3;
  // Drift injected into the initial guess at every chain step: an extra yaw
  // (degrees) and an extra log scale (not in the measurements).
  double drift_yaw_deg = 0.5;
  double drift_log_scale = 0.005;
  // Extra loop edges between random distant nodes whose measurement is
  // wrong by a large random transform (>= 0).
  int num_outlier_loops = 0;
  // Metric (SE(3)) graph: true scales 1, no scale noise or drift, nodes
  // flagged metric.
  bool metric = false;
  std::uint64_t seed = 1;

  // Throws magist3r::Error naming the first bad field.
  void Check() const;
};

struct SyntheticPoseGraph {
  // Node 0 is fixed at its true pose; the others start at the drifting
  // dead-reckoning guess.
  PoseGraph graph;
  std::vector<Sim3d> world_from_node_truth;
  // Indices of the outlier edges in graph.
  std::vector<int> outlier_edges;
};

SyntheticPoseGraph MakeSyntheticPoseGraph(const SyntheticPoseGraphOptions& options);

// RMS distance between the node positions (world_from_node translations) of
// `graph` and `truth` (same size), without any alignment.
double NodePositionRmse(const PoseGraph& graph, const std::vector<Sim3d>& truth);

}  // namespace magist3r
