#include "magist3r/backend/pose_graph.h"

#include <Eigen/Eigenvalues>
#include <cmath>
#include <numeric>

#include "magist3r/util/check.h"

namespace magist3r {
namespace {

bool FinitePose(const Sim3d& t) {
  return std::isfinite(t.scale) && t.rotation.coeffs().allFinite() && t.translation.allFinite();
}

// Union-find with path halving.
int Find(std::vector<int>& parent, int i) {
  while (parent[i] != i) {
    parent[i] = parent[parent[i]];
    i = parent[i];
  }
  return i;
}

}  // namespace

const char* PoseGraphEdgeTypeName(PoseGraphEdgeType type) {
  switch (type) {
    case PoseGraphEdgeType::kIntraAgentMerge:
      return "intra_merge";
    case PoseGraphEdgeType::kIntraAgentLoop:
      return "intra_loop";
    case PoseGraphEdgeType::kInterAgentLoop:
      return "inter_loop";
  }
  return "unknown";
}

int PoseGraph::AddNode(const PoseGraphNode& node) {
  const int id = NumNodes();
  MAGIST3R_REQUIRE(FinitePose(node.world_from_node), "pose graph node ", id,
                   ": world_from_node is not finite");
  MAGIST3R_REQUIRE(node.world_from_node.scale > 0, "pose graph node ", id,
                   ": world_from_node scale must be positive, got ", node.world_from_node.scale);
  MAGIST3R_REQUIRE(std::abs(node.world_from_node.rotation.norm() - 1.0) < 1e-6, "pose graph node ",
                   id, ": world_from_node rotation is not a unit quaternion");
  nodes_.push_back(node);
  return id;
}

int PoseGraph::AddNode(const Sim3d& world_from_node, bool fixed, bool metric) {
  PoseGraphNode node;
  node.world_from_node = world_from_node;
  node.fixed = fixed;
  node.metric = metric;
  return AddNode(node);
}

int PoseGraph::AddEdge(const PoseGraphEdge& edge) {
  const int id = NumEdges();
  const auto name = [&] {
    return StrCat("pose graph edge ", id, " (", PoseGraphEdgeTypeName(edge.type), ", target ",
                  edge.target, ", source ", edge.source, ")");
  };
  MAGIST3R_REQUIRE(edge.target >= 0 && edge.target < NumNodes(), name(),
                   ": target is not a node (the graph has ", NumNodes(), " nodes)");
  MAGIST3R_REQUIRE(edge.source >= 0 && edge.source < NumNodes(), name(),
                   ": source is not a node (the graph has ", NumNodes(), " nodes)");
  MAGIST3R_REQUIRE(edge.target != edge.source, name(), ": target and source are the same node");
  MAGIST3R_REQUIRE(FinitePose(edge.target_from_source), name(),
                   ": target_from_source is not finite");
  MAGIST3R_REQUIRE(edge.target_from_source.scale > 0, name(),
                   ": target_from_source scale must be positive, got ",
                   edge.target_from_source.scale);
  MAGIST3R_REQUIRE(std::abs(edge.target_from_source.rotation.norm() - 1.0) < 1e-6, name(),
                   ": target_from_source rotation is not a unit quaternion");
  const Eigen::Matrix<double, 7, 7>& info = edge.information;
  MAGIST3R_REQUIRE(info.allFinite(), name(), ": information is not finite");
  const double max_abs = info.cwiseAbs().maxCoeff();
  MAGIST3R_REQUIRE(max_abs > 0, name(), ": information is zero");
  MAGIST3R_REQUIRE((info - info.transpose()).cwiseAbs().maxCoeff() <= 1e-9 * max_abs, name(),
                   ": information is not symmetric");
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, 7, 7>> es(info, Eigen::EigenvaluesOnly);
  MAGIST3R_REQUIRE(es.eigenvalues().minCoeff() >= -1e-9 * es.eigenvalues().maxCoeff(), name(),
                   ": information is not positive semi-definite (smallest eigenvalue ",
                   es.eigenvalues().minCoeff(), ")");
  edges_.push_back(edge);
  edges_.back().target_from_source.rotation.normalize();
  return id;
}

const PoseGraphNode& PoseGraph::node(int i) const {
  MAGIST3R_CHECK(i >= 0 && i < NumNodes(), "node ", i, " out of range");
  return nodes_[i];
}

const PoseGraphEdge& PoseGraph::edge(int i) const {
  MAGIST3R_CHECK(i >= 0 && i < NumEdges(), "edge ", i, " out of range");
  return edges_[i];
}

PoseGraphNode& PoseGraph::MutableNode(int i) {
  MAGIST3R_CHECK(i >= 0 && i < NumNodes(), "node ", i, " out of range");
  return nodes_[i];
}

void PoseGraph::SetWorldFromNode(int i, const Sim3d& world_from_node) {
  MAGIST3R_CHECK(FinitePose(world_from_node) && world_from_node.scale > 0, "node ", i,
                 ": bad pose");
  MutableNode(i).world_from_node = world_from_node;
}

void PoseGraph::SetFixed(int i, bool fixed) { MutableNode(i).fixed = fixed; }

void PoseGraph::ScaleEdgeInformation(int i, double factor) {
  MAGIST3R_CHECK(i >= 0 && i < NumEdges(), "edge ", i, " out of range");
  MAGIST3R_CHECK(std::isfinite(factor) && factor > 0, "information factor ", factor);
  edges_[i].information *= factor;
}

void PoseGraph::SetMetric(int i, bool metric) { MutableNode(i).metric = metric; }

std::vector<PoseGraphEdge> PoseGraph::RemoveEdges(const std::function<bool(const PoseGraphEdge&)>& drop) {
  std::vector<PoseGraphEdge> removed, kept;
  for (PoseGraphEdge& e : edges_) (drop(e) ? removed : kept).push_back(std::move(e));
  edges_ = std::move(kept);
  return removed;
}

void PoseGraph::FixComponent(int node) {
  const PoseGraphComponents c = ConnectedComponents();
  for (const int i : c.nodes.at(c.component_of_node.at(node))) nodes_[i].fixed = true;
}

PoseGraphComponents PoseGraph::ConnectedComponents() const {
  const int n = NumNodes();
  std::vector<int> parent(n);
  std::iota(parent.begin(), parent.end(), 0);
  for (const PoseGraphEdge& e : edges_) {
    const int a = Find(parent, e.target), b = Find(parent, e.source);
    // The smaller index becomes the root, so a root is its component's
    // smallest node.
    if (a < b) parent[b] = a;
    if (b < a) parent[a] = b;
  }
  PoseGraphComponents out;
  out.component_of_node.assign(n, -1);
  for (int i = 0; i < n; ++i) {
    const int root = Find(parent, i);
    if (root == i) {
      out.component_of_node[i] = out.NumComponents();
      out.nodes.emplace_back();
    } else {
      out.component_of_node[i] = out.component_of_node[root];  // root < i: already numbered
    }
    out.nodes[out.component_of_node[i]].push_back(i);
  }
  return out;
}

}  // namespace magist3r
