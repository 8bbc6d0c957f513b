#include "magist3r/official/pose_graph.h"

#include <algorithm>
#include <cmath>

#include "magist3r/backend/pose_graph.h"
#include "magist3r/backend/pose_graph_optimizer.h"
#include "magist3r/util/check.h"

namespace magist3r::official {
namespace {

// np.median: the mean of the two middle values for an even count.
double Median(std::vector<double> v) {
  MAGIST3R_CHECK(!v.empty(), "median of nothing");
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

}  // namespace

OfficialPgoResult OptimizeWindows(const std::vector<Sim3d>& nodes, const std::map<int, WindowEdge>& anchors,
                                  const std::map<int, WindowEdge>& loops) {
  MAGIST3R_REQUIRE(!nodes.empty(), "pose graph: no windows");
  OfficialPgoResult r;
  PoseGraph graph;
  for (std::size_t w = 0; w < nodes.size(); ++w) graph.AddNode(nodes[w], /*fixed=*/w == 0);
  auto add = [&](int w, const WindowEdge& e, double info, PoseGraphEdgeType type) {
    MAGIST3R_REQUIRE(e.from >= 0 && e.from < static_cast<int>(nodes.size()) && w >= 0 &&
                         w < static_cast<int>(nodes.size()) && e.from != w,
                     "pose graph: edge ", e.from, " -> ", w, " outside the ", nodes.size(), " windows");
    PoseGraphEdge edge;
    edge.target = e.from;
    edge.source = w;
    edge.target_from_source = nodes[e.from].Inverse() * e.global_from_local;
    edge.information = info * Eigen::Matrix<double, 7, 7>::Identity();
    edge.type = type;
    graph.AddEdge(edge);
  };
  for (const auto& [w, a] : anchors) {
    const double info = 1.0 / std::max(a.weight * a.weight, 1e-6);
    r.anchor_information.push_back(info);
    add(w, a, info, PoseGraphEdgeType::kIntraAgentMerge);
  }
  if (!loops.empty()) {
    std::vector<double> quality;
    for (const auto& [w, l] : loops) quality.push_back(l.weight);
    // Without anchor edges there is no scale for the loops' weights; recon.py
    // would take the median of nothing (NaN): the loops are left out.
    if (!r.anchor_information.empty() && Median(quality) > 0) {
      const double lam = 0.02 * Median(r.anchor_information) / Median(quality);
      for (const auto& [w, l] : loops) {
        r.loop_information.push_back(lam * l.weight);
        if (lam * l.weight > 0) add(w, l, lam * l.weight, PoseGraphEdgeType::kIntraAgentLoop);
      }
    }
  }
  PoseGraphOptions o;
  o.max_iterations = 20;
  o.loss = "cauchy";
  o.loss_scale = 2.0;
  const PoseGraphSummary s = OptimizePoseGraph(o, &graph);
  r.report = s.BriefReport();
  for (std::size_t w = 0; w < nodes.size(); ++w) {
    r.nodes.push_back(graph.WorldFromNode(static_cast<int>(w)));
    r.corrections.push_back(r.nodes.back() * nodes[w].Inverse());
  }
  return r;
}

}  // namespace magist3r::official
