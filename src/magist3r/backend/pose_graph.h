// The pose graph: one node per submap (world_from_node, Sim(3), or SE(3) for a
// metric node whose scale is known), edges that measure target_from_source
// between two nodes with a 7x7 information. Edges have the meaning of
// map/'s SubmapEdge and alignment/'s SubmapAlignment (this layer includes
// neither): the measurement maps the source node's frame into the target's,
// meas ~ world_from_target^-1 * world_from_source, and the information lives
// in the right-perturbation tangent meas * Exp(d), d = [rho, phi, sigma]
// (geometry/lie.h). Optimisation: backend/pose_graph_optimizer.h.
#pragma once

#include <Eigen/Core>
#include <functional>
#include <string>
#include <vector>

#include "magist3r/geometry/sim3d.h"

namespace magist3r {

// Where an edge came from (for reporting; every type is optimised alike).
enum class PoseGraphEdgeType {
  kIntraAgentMerge = 0,  // consecutive submaps of one agent, merged
  kIntraAgentLoop = 1,   // a loop closure within one agent
  kInterAgentLoop = 2,   // a loop closure between two agents
};
inline constexpr int kNumPoseGraphEdgeTypes = 3;
// "intra_merge", "intra_loop", "inter_loop".
const char* PoseGraphEdgeTypeName(PoseGraphEdgeType type);

struct PoseGraphNode {
  Sim3d world_from_node;
  // Held at its pose by the optimiser (the world node, or a whole anchored
  // component).
  bool fixed = false;
  // The node's scale is known (SE(3) node): the optimiser keeps
  // world_from_node.scale at its value (1 for metric submaps in a metric
  // world) and moves only rotation and translation.
  bool metric = false;
};

struct PoseGraphEdge {
  int target = 0;  // node index
  int source = 0;  // node index
  Sim3d target_from_source;
  // Inverse covariance of target_from_source in its right-perturbation
  // tangent [rho, phi, sigma]; symmetric positive semi-definite, not zero.
  Eigen::Matrix<double, 7, 7> information = Eigen::Matrix<double, 7, 7>::Identity();
  PoseGraphEdgeType type = PoseGraphEdgeType::kIntraAgentMerge;
};

// Connected components of the graph's edges (fixed flags ignored).
struct PoseGraphComponents {
  // Component index of every node; components are numbered in the order of
  // their smallest node, a node without edges is a component of its own.
  std::vector<int> component_of_node;
  // The nodes of each component, ascending.
  std::vector<std::vector<int>> nodes;
  int NumComponents() const { return static_cast<int>(nodes.size()); }
};

class PoseGraph {
 public:
  // Returns the new node's index (0, 1, ...). Throws magist3r::Error if the
  // pose is not finite or its scale is not positive.
  int AddNode(const PoseGraphNode& node);
  int AddNode(const Sim3d& world_from_node, bool fixed = false, bool metric = false);
  // Returns the new edge's index. Throws magist3r::Error (naming the edge) if
  // a node index is out of range, target == source, the measurement is not
  // finite or its scale is not positive, or the information is not finite,
  // not symmetric, not positive semi-definite or zero.
  int AddEdge(const PoseGraphEdge& edge);

  int NumNodes() const { return static_cast<int>(nodes_.size()); }
  int NumEdges() const { return static_cast<int>(edges_.size()); }
  const PoseGraphNode& node(int i) const;
  const PoseGraphEdge& edge(int i) const;
  const std::vector<PoseGraphNode>& nodes() const { return nodes_; }
  const std::vector<PoseGraphEdge>& edges() const { return edges_; }

  const Sim3d& WorldFromNode(int i) const { return node(i).world_from_node; }
  void SetWorldFromNode(int i, const Sim3d& world_from_node);
  void SetFixed(int i, bool fixed);
  // Multiplies edge i's information by `factor` (> 0, finite).
  void ScaleEdgeInformation(int i, double factor);
  void SetMetric(int i, bool metric);
  // Takes out every edge for which `drop` is true (the others keep their
  // order; edge indices after a removed one shift down) and returns them.
  std::vector<PoseGraphEdge> RemoveEdges(const std::function<bool(const PoseGraphEdge&)>& drop);
  // Fixes every node connected to `node` through edges, `node` included.
  void FixComponent(int node);

  PoseGraphComponents ConnectedComponents() const;

 private:
  PoseGraphNode& MutableNode(int i);

  std::vector<PoseGraphNode> nodes_;
  std::vector<PoseGraphEdge> edges_;
};

}  // namespace magist3r
