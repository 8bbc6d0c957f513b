// The pose graph and its optimisation on graphs with known truth.
#include "magist3r/backend/pose_graph.h"

#include <gmock/gmock.h>
#include <map>
#include <gtest/gtest.h>

#include <string>

#include "magist3r/backend/pose_graph_optimizer.h"
#include "magist3r/testing/synthetic_pose_graph.h"
#include "magist3r/geometry/lie.h"
#include "magist3r/util/check.h"

namespace magist3r {
namespace {

using ::testing::HasSubstr;

// Runs f and expects a magist3r::Error whose message contains `text`.
template <typename F>
void ExpectError(F f, const std::string& text) {
  try {
    f();
    ADD_FAILURE() << "no error; expected one containing '" << text << "'";
  } catch (const Error& e) {
    EXPECT_THAT(std::string(e.what()), HasSubstr(text));
  }
}

SyntheticPoseGraphOptions SmallRing() {
  SyntheticPoseGraphOptions o;
  o.num_nodes = 120;
  o.nodes_per_lap = 40;
  o.loop_every = 4;
  o.seed = 21;
  return o;
}

TEST(PoseGraph, AddEdgeRejectsBadEdgesNamingThem) {
  PoseGraph g;
  g.AddNode(Sim3d());
  g.AddNode(Sim3d());
  PoseGraphEdge e;
  e.target = 0;
  e.source = 1;
  EXPECT_EQ(g.AddEdge(e), 0);

  PoseGraphEdge bad = e;
  bad.source = 2;
  ExpectError([&] { g.AddEdge(bad); }, "edge 1 (intra_merge, target 0, source 2): source is not");
  bad = e;
  bad.target = -1;
  ExpectError([&] { g.AddEdge(bad); }, "target is not a node");
  bad = e;
  bad.source = 0;
  ExpectError([&] { g.AddEdge(bad); }, "same node");
  bad = e;
  bad.target_from_source.scale = 0;
  ExpectError([&] { g.AddEdge(bad); }, "scale must be positive");
  bad = e;
  bad.information(0, 1) = 0.5;
  ExpectError([&] { g.AddEdge(bad); }, "not symmetric");
  bad = e;
  bad.information(3, 3) = -1;
  ExpectError([&] { g.AddEdge(bad); }, "not positive semi-definite");
  bad = e;
  bad.information.setZero();
  ExpectError([&] { g.AddEdge(bad); }, "information is zero");
  bad = e;
  bad.information(2, 2) = std::numeric_limits<double>::infinity();
  ExpectError([&] { g.AddEdge(bad); }, "not finite");
  EXPECT_EQ(g.NumEdges(), 1);
  ExpectError(
      [&] { g.AddNode(Sim3d(-1.0, Eigen::Quaterniond::Identity(), Eigen::Vector3d::Zero())); },
      "node 2: world_from_node scale must be positive");
}

TEST(PoseGraph, ConnectedComponentsAndFixComponent) {
  PoseGraph g;
  for (int i = 0; i < 7; ++i) g.AddNode(Sim3d());
  const auto link = [&](int t, int s) {
    PoseGraphEdge e;
    e.target = t;
    e.source = s;
    g.AddEdge(e);
  };
  link(4, 2);
  link(0, 5);
  link(2, 6);
  // {0,5} {1} {2,4,6} {3}
  const PoseGraphComponents c = g.ConnectedComponents();
  ASSERT_EQ(c.NumComponents(), 4);
  EXPECT_EQ(c.nodes[0], (std::vector<int>{0, 5}));
  EXPECT_EQ(c.nodes[1], (std::vector<int>{1}));
  EXPECT_EQ(c.nodes[2], (std::vector<int>{2, 4, 6}));
  EXPECT_EQ(c.nodes[3], (std::vector<int>{3}));
  EXPECT_EQ(c.component_of_node, (std::vector<int>{0, 1, 2, 3, 2, 0, 2}));
  g.FixComponent(6);
  for (int i = 0; i < 7; ++i) EXPECT_EQ(g.node(i).fixed, i == 2 || i == 4 || i == 6) << i;
}

TEST(PoseGraphOptions, BadOptionsThrowNamingTheField) {
  EXPECT_NO_THROW(PoseGraphOptions().Check());
  const auto expect_bad = [](auto mutate, const std::string& field) {
    PoseGraphOptions o;
    mutate(o);
    ExpectError([&] { o.Check(); }, "PoseGraphOptions." + field);
    PoseGraph g;
    ExpectError([&] { OptimizePoseGraph(o, &g); }, "PoseGraphOptions." + field);
  };
  expect_bad([](PoseGraphOptions& o) { o.max_iterations = 0; }, "max_iterations");
  expect_bad([](PoseGraphOptions& o) { o.function_tolerance = -1; }, "function_tolerance");
  expect_bad([](PoseGraphOptions& o) { o.gradient_tolerance = NAN; }, "gradient_tolerance");
  expect_bad([](PoseGraphOptions& o) { o.parameter_tolerance = -1e-3; }, "parameter_tolerance");
  expect_bad([](PoseGraphOptions& o) { o.loss = "tukey"; }, "loss");
  expect_bad([](PoseGraphOptions& o) { o.loss_scale = 0; }, "loss_scale");
  expect_bad([](PoseGraphOptions& o) { o.linear_solver = "sparse_schur"; }, "linear_solver");
  expect_bad([](PoseGraphOptions& o) { o.sparse_library = "cx_sparse"; }, "sparse_library");
  expect_bad([](PoseGraphOptions& o) { o.num_threads = 0; }, "num_threads");
}

TEST(SyntheticPoseGraph, BadOptionsThrowNamingTheField) {
  SyntheticPoseGraphOptions o;
  o.nodes_per_lap = 2;
  ExpectError([&] { MakeSyntheticPoseGraph(o); }, "SyntheticPoseGraphOptions.nodes_per_lap");
  o = SyntheticPoseGraphOptions();
  o.translation_noise = -1;
  ExpectError([&] { MakeSyntheticPoseGraph(o); }, "SyntheticPoseGraphOptions.translation_noise");
}

// The least-squares optimum of the same graph, found from the true poses.
PoseGraph OptimumFromTruth(const SyntheticPoseGraph& s, const PoseGraphOptions& options) {
  PoseGraph g = s.graph;
  for (int i = 0; i < g.NumNodes(); ++i) g.SetWorldFromNode(i, s.world_from_node_truth[i]);
  OptimizePoseGraph(options, &g);
  return g;
}

double MaxPositionDifference(const PoseGraph& a, const PoseGraph& b) {
  double d = 0;
  for (int i = 0; i < a.NumNodes(); ++i) {
    d = std::max(d, (a.WorldFromNode(i).translation - b.WorldFromNode(i).translation).norm());
  }
  return d;
}

TEST(PoseGraphOptimizer, LoopClosureRemovesInjectedDrift) {
  SyntheticPoseGraph s = MakeSyntheticPoseGraph(SmallRing());
  const double ate_before = NodePositionRmse(s.graph, s.world_from_node_truth);
  PoseGraphOptions options;
  const PoseGraphSummary summary = OptimizePoseGraph(options, &s.graph);
  const double ate_after = NodePositionRmse(s.graph, s.world_from_node_truth);
  EXPECT_TRUE(summary.usable) << summary.FullReport();
  EXPECT_EQ(summary.termination, "CONVERGENCE") << summary.FullReport();
  EXPECT_GT(ate_before, 3.0);  // the drift is real (ring radius 10)
  // What is left is the measurement noise (0.02 per step, 0.3 degrees).
  EXPECT_LT(ate_after, 0.3) << summary.FullReport();
  EXPECT_GT(ate_before / ate_after, 30.0) << ate_before << " -> " << ate_after;
  EXPECT_LT(summary.final_cost, 1e-2 * summary.initial_cost);
  // The optimum reached from the drifting guess is the one reached from the
  // truth: no local minimum.
  const PoseGraph optimum = OptimumFromTruth(s, options);
  EXPECT_LT(MaxPositionDifference(s.graph, optimum), 1e-3);
  // Scales too (the truth has a random scale per node).
  double log_scale_err = 0;
  for (int i = 0; i < s.graph.NumNodes(); ++i) {
    log_scale_err = std::max(log_scale_err, std::abs(std::log(s.graph.WorldFromNode(i).scale /
                                                              s.world_from_node_truth[i].scale)));
  }
  EXPECT_LT(log_scale_err, 0.05);
  // The fixed world node did not move.
  EXPECT_LT((s.graph.WorldFromNode(0).translation - s.world_from_node_truth[0].translation).norm(),
            1e-12);

  // Summary: anchored, no gauge, statistics for both edge types.
  EXPECT_EQ(summary.num_nodes, 120);
  EXPECT_EQ(summary.num_edges, 119 + 20);
  EXPECT_EQ(summary.num_fixed_nodes, 1);
  EXPECT_EQ(summary.num_variable_nodes, 119);
  EXPECT_TRUE(summary.gauge_nodes.empty());
  EXPECT_EQ(summary.components.NumComponents(), 1);
  EXPECT_TRUE(summary.component_anchored[0]);
  ASSERT_EQ(summary.edge_stats.size(), 2u);
  EXPECT_EQ(summary.edge_stats[0].type, PoseGraphEdgeType::kIntraAgentMerge);
  EXPECT_EQ(summary.edge_stats[0].count, 119);
  EXPECT_EQ(summary.edge_stats[1].type, PoseGraphEdgeType::kIntraAgentLoop);
  EXPECT_EQ(summary.edge_stats[1].count, 20);
  // The loops carried the drift; after the solve every edge fits its noise
  // (whitened rms near sqrt(7) = 2.6).
  EXPECT_GT(summary.edge_stats[1].whitened_rms_before, 100.0);
  for (const PoseGraphEdgeStats& st : summary.edge_stats) {
    EXPECT_LT(st.whitened_rms_after, 4.0) << summary.FullReport();
    EXPECT_LT(st.rotation_deg_rms_after, 1.0);
  }
  const std::string report = summary.FullReport();
  EXPECT_THAT(report, HasSubstr("intra_merge"));
  EXPECT_THAT(report, HasSubstr("intra_loop"));
  EXPECT_THAT(report, HasSubstr("CONVERGENCE"));
  EXPECT_THAT(report, HasSubstr("SPARSE_NORMAL_CHOLESKY"));
  EXPECT_THAT(report, HasSubstr("huber(3.75)"));
}

TEST(PoseGraphOptimizer, LocalSolveMovesOnlyTheWindowAndIsTheFullSolveWhenTheWindowHoldsAll) {
  const SyntheticPoseGraph s = MakeSyntheticPoseGraph(SmallRing());
  PoseGraphOptions options;
  // A window of 30 nodes around the last node: only they move; their other
  // neighbours are held (they are in the sub-problem, fixed), the rest is
  // not touched.
  PoseGraph local = s.graph;
  const LocalSolve l = OptimizePoseGraphLocally(options, &local, {119}, 30);
  EXPECT_TRUE(l.summary.usable) << l.summary.FullReport();
  EXPECT_EQ(l.free_nodes, 30);
  EXPECT_GT(l.held_nodes, 0);
  EXPECT_EQ(l.summary.num_nodes, l.free_nodes + l.held_nodes);
  EXPECT_EQ(l.summary.num_fixed_nodes, l.held_nodes);
  int moved = 0;
  for (int i = 0; i < local.NumNodes(); ++i)
    moved += (local.WorldFromNode(i).translation - s.graph.WorldFromNode(i).translation).norm() > 1e-9;
  EXPECT_GT(moved, 20);
  EXPECT_LE(moved, 30);
  EXPECT_LT((local.WorldFromNode(0).translation - s.graph.WorldFromNode(0).translation).norm(), 1e-12);
  // The window's own edges fit better than before (its cost fell).
  EXPECT_LT(l.summary.final_cost, l.summary.initial_cost);
  // A window holding every node is the full solve.
  PoseGraph all = s.graph, full = s.graph;
  const LocalSolve w = OptimizePoseGraphLocally(options, &all, {5}, 1000);
  EXPECT_EQ(w.free_nodes, 120);
  EXPECT_EQ(w.held_nodes, 0);
  OptimizePoseGraph(options, &full);
  EXPECT_LT(MaxPositionDifference(all, full), 1e-6);
  ExpectError([&] { OptimizePoseGraphLocally(options, &all, {0}, 0); }, "max_free_nodes");
}

TEST(PoseGraphOptimizer, CauchyLossDownWeightsAWrongLoopEdge) {
  SyntheticPoseGraphOptions so = SmallRing();
  so.num_outlier_loops = 1;
  so.drift_yaw_deg = 0.2;
  so.drift_log_scale = 0.002;

  SyntheticPoseGraph plain = MakeSyntheticPoseGraph(so);
  ASSERT_EQ(plain.outlier_edges.size(), 1u);
  PoseGraphOptions options;
  options.loss = "none";
  OptimizePoseGraph(options, &plain.graph);
  const double ate_plain = NodePositionRmse(plain.graph, plain.world_from_node_truth);

  SyntheticPoseGraph robust = MakeSyntheticPoseGraph(so);
  options.loss = "cauchy";
  options.loss_scale = 3.0;
  const PoseGraphSummary summary = OptimizePoseGraph(options, &robust.graph);
  const double ate_robust = NodePositionRmse(robust.graph, robust.world_from_node_truth);

  // The same graph without the outlier, as the reference.
  so.num_outlier_loops = 0;
  SyntheticPoseGraph clean = MakeSyntheticPoseGraph(so);
  OptimizePoseGraph(PoseGraphOptions(), &clean.graph);
  const double ate_clean = NodePositionRmse(clean.graph, clean.world_from_node_truth);

  EXPECT_GT(ate_plain, 1.0) << "the outlier should hurt least squares";
  EXPECT_LT(ate_robust, 0.3) << summary.FullReport();
  EXPECT_GT(ate_plain / ate_robust, 5.0) << ate_plain << " vs " << ate_robust;
  EXPECT_LT(ate_robust, 1.5 * ate_clean + 0.02) << ate_robust << " vs clean " << ate_clean;
  // The outlier stays unexplained, the inliers fit.
  const std::vector<double> r = WhitenedEdgeResiduals(robust.graph);
  const int outlier = robust.outlier_edges[0];
  EXPECT_GT(r[outlier], 100.0);
  for (int i = 0; i < robust.graph.NumEdges(); ++i) {
    if (i != outlier) {
      EXPECT_LT(r[i], 8.0) << "edge " << i;
    }
  }
}

TEST(PoseGraphOptimizer, MetricGraphKeepsScalesAtOne) {
  SyntheticPoseGraphOptions so = SmallRing();
  so.metric = true;
  SyntheticPoseGraph s = MakeSyntheticPoseGraph(so);
  for (const PoseGraphNode& node : s.graph.nodes()) ASSERT_TRUE(node.metric);
  // Flags per node.
  const double ate_before = NodePositionRmse(s.graph, s.world_from_node_truth);
  const PoseGraphSummary summary = OptimizePoseGraph(PoseGraphOptions(), &s.graph);
  EXPECT_EQ(summary.num_metric_nodes, 120);
  for (const PoseGraphNode& node : s.graph.nodes()) EXPECT_EQ(node.world_from_node.scale, 1.0);
  const double ate_after = NodePositionRmse(s.graph, s.world_from_node_truth);
  EXPECT_GT(ate_before / ate_after, 20.0) << ate_before << " -> " << ate_after;

  // The graph option does the same for nodes not flagged, even on Sim(3)
  // measurements: the scale does not move.
  SyntheticPoseGraph t = MakeSyntheticPoseGraph(SmallRing());
  std::vector<double> scales;
  for (const PoseGraphNode& node : t.graph.nodes()) scales.push_back(node.world_from_node.scale);
  PoseGraphOptions options;
  options.metric = true;
  OptimizePoseGraph(options, &t.graph);
  for (int i = 0; i < t.graph.NumNodes(); ++i) {
    EXPECT_EQ(t.graph.WorldFromNode(i).scale, scales[i]) << i;
  }
}

TEST(PoseGraphOptimizer, MixedGraphHoldsOnlyMetricNodeScales) {
  SyntheticPoseGraphOptions so = SmallRing();
  // Truth and guess at scale 1, so the metric nodes are right at 1.
  so.scale_spread = 0;
  so.drift_log_scale = 0;
  SyntheticPoseGraph s = MakeSyntheticPoseGraph(so);
  // Every third node is metric: its scale (1) is known; the others start
  // at the dead-reckoning scale.
  for (int i = 0; i < s.graph.NumNodes(); i += 3) {
    s.graph.SetMetric(i, true);
    Sim3d t = s.graph.WorldFromNode(i);
    t.scale = 1.0;
    s.graph.SetWorldFromNode(i, t);
  }
  const double ate_before = NodePositionRmse(s.graph, s.world_from_node_truth);
  const PoseGraphSummary summary = OptimizePoseGraph(PoseGraphOptions(), &s.graph);
  EXPECT_EQ(summary.num_metric_nodes, 40);
  bool some_scale_moved = false;
  for (int i = 0; i < s.graph.NumNodes(); ++i) {
    if (i % 3 == 0) {
      EXPECT_EQ(s.graph.WorldFromNode(i).scale, 1.0) << i;
    } else {
      some_scale_moved |= s.graph.WorldFromNode(i).scale != 1.0;
    }
  }
  EXPECT_TRUE(some_scale_moved);
  EXPECT_LT(NodePositionRmse(s.graph, s.world_from_node_truth), 0.05 * ate_before);
}

// Two agents that never met: two components. Agent A is anchored at the
// world node; agent B gets a gauge node and stays in its own frame.
TEST(PoseGraphOptimizer, DisconnectedComponentsStayApartWithOneGaugeEach) {
  SyntheticPoseGraphOptions so = SmallRing();
  so.num_nodes = 60;
  SyntheticPoseGraph a = MakeSyntheticPoseGraph(so);
  so.seed = 99;
  SyntheticPoseGraph b = MakeSyntheticPoseGraph(so);
  // B's frame is far from the world frame (nothing ties it there).
  Vector7d offset_xi;
  offset_xi << 50, -20, 5, 0.3, -0.5, 1.0, 0.7;
  const Sim3d offset = Sim3Exp(offset_xi);

  PoseGraph g;
  for (const PoseGraphNode& n : a.graph.nodes()) g.AddNode(n);
  const int base = g.NumNodes();
  for (const PoseGraphNode& n : b.graph.nodes()) {
    PoseGraphNode m = n;
    m.fixed = false;
    m.world_from_node = offset * n.world_from_node;
    g.AddNode(m);
  }
  for (const PoseGraphEdge& e : a.graph.edges()) g.AddEdge(e);
  for (PoseGraphEdge e : b.graph.edges()) {
    e.target += base;
    e.source += base;
    e.type = PoseGraphEdgeType::kInterAgentLoop;  // any type; for the report
    g.AddEdge(e);
  }
  g.AddNode(Sim3d());  // an isolated node: its own component, no gauge needed
  const Sim3d gauge_before = g.WorldFromNode(base);

  const PoseGraphSummary summary = OptimizePoseGraph(PoseGraphOptions(), &g);
  ASSERT_TRUE(summary.usable) << summary.FullReport();
  ASSERT_EQ(summary.components.NumComponents(), 3);
  EXPECT_EQ(summary.component_anchored, (std::vector<bool>{true, false, false}));
  EXPECT_EQ(summary.gauge_nodes, (std::vector<int>{base}));
  EXPECT_TRUE(summary.node_anchored[0]);
  EXPECT_TRUE(summary.node_anchored[base - 1]);
  EXPECT_FALSE(summary.node_anchored[base]);
  EXPECT_FALSE(summary.node_anchored[2 * base]);
  EXPECT_EQ(summary.num_variable_nodes, 2 * base - 2);
  EXPECT_FALSE(g.node(base).fixed);  // the gauge is not written into the graph
  EXPECT_THAT(summary.FullReport(), HasSubstr("gauge nodes: " + std::to_string(base)));

  // The gauge node did not move. Each component reached the optimum it has
  // alone: A's with its world node, B's with its first node held where it
  // started (offset * B's optimum: a Sim(3) graph is invariant under a
  // common similarity), so nothing pulled the components together.
  EXPECT_LT((g.WorldFromNode(base).translation - gauge_before.translation).norm(), 1e-12);
  OptimizePoseGraph(PoseGraphOptions(), &a.graph);
  OptimizePoseGraph(PoseGraphOptions(), &b.graph);
  double a_diff = 0, b_diff = 0;
  for (int i = 0; i < base; ++i) {
    a_diff = std::max(
        a_diff, (g.WorldFromNode(i).translation - a.graph.WorldFromNode(i).translation).norm());
    const Sim3d expected = offset * b.graph.WorldFromNode(i);
    b_diff =
        std::max(b_diff, (g.WorldFromNode(base + i).translation - expected.translation).norm() /
                             offset.scale);
  }
  EXPECT_LT(a_diff, 1e-4);
  EXPECT_LT(b_diff, 1e-4);
  EXPECT_LT(NodePositionRmse(a.graph, a.world_from_node_truth), 0.3);
  // The isolated node is untouched.
  EXPECT_EQ(g.WorldFromNode(2 * base).translation, Eigen::Vector3d::Zero());
}

TEST(PoseGraphOptimizer, WithoutAnyFixedNodeEachComponentGetsAGauge) {
  SyntheticPoseGraphOptions so = SmallRing();
  so.num_nodes = 50;
  SyntheticPoseGraph s = MakeSyntheticPoseGraph(so);
  s.graph.SetFixed(0, false);
  const PoseGraphSummary summary = OptimizePoseGraph(PoseGraphOptions(), &s.graph);
  EXPECT_EQ(summary.gauge_nodes, (std::vector<int>{0}));
  EXPECT_EQ(summary.num_fixed_nodes, 0);
  EXPECT_FALSE(summary.node_anchored[0]);
  EXPECT_EQ(summary.termination, "CONVERGENCE");
}

TEST(PoseGraphOptimizer, LinearSolversAgree) {
  SyntheticPoseGraphOptions so = SmallRing();
  so.num_nodes = 60;
  SyntheticPoseGraph ref = MakeSyntheticPoseGraph(so);
  PoseGraphOptions options;
  options.function_tolerance = 1e-12;
  options.parameter_tolerance = 1e-12;
  OptimizePoseGraph(options, &ref.graph);
  struct Variant {
    std::string solver, library;
    int threads;
  };
  for (const Variant& v : {Variant{"sparse_normal_cholesky", "suite_sparse", 1},
                           Variant{"sparse_normal_cholesky", "eigen_sparse", 2},
                           Variant{"dense_normal_cholesky", "auto", 1},
                           Variant{"dense_qr", "auto", 1}, Variant{"cgnr", "auto", 2}}) {
    SyntheticPoseGraph s = MakeSyntheticPoseGraph(so);
    options.linear_solver = v.solver;
    options.sparse_library = v.library;
    options.num_threads = v.threads;
    options.max_iterations = 200;
    const PoseGraphSummary summary = OptimizePoseGraph(options, &s.graph);
    ASSERT_TRUE(summary.usable) << v.solver << "\n" << summary.FullReport();
    double diff = 0;
    for (int i = 0; i < s.graph.NumNodes(); ++i) {
      diff = std::max(
          diff,
          (s.graph.WorldFromNode(i).translation - ref.graph.WorldFromNode(i).translation).norm());
    }
    EXPECT_LT(diff, v.solver == "cgnr" ? 1e-3 : 1e-6) << v.solver << " " << v.library;
  }
}

TEST(PoseGraphOptimizer, NoEdgesIsNothingToDo) {
  PoseGraph g;
  g.AddNode(Sim3d());
  g.AddNode(Sim3d(2.0, Eigen::Quaterniond::Identity(), Eigen::Vector3d(1, 2, 3)));
  const PoseGraphSummary summary = OptimizePoseGraph(PoseGraphOptions(), &g);
  EXPECT_EQ(summary.termination, "NO_EDGES");
  EXPECT_TRUE(summary.usable);
  EXPECT_TRUE(summary.gauge_nodes.empty());
  EXPECT_EQ(g.WorldFromNode(1).scale, 2.0);
}

}  // namespace
}  // namespace magist3r

namespace magist3r {
namespace {

// Calibration report: with the generator's informations (the inverse of the
// noise it draws) the chi-square per degree of freedom after optimisation is
// what a least-squares fit leaves; informations four times too confident
// show up as four times that.
TEST(PoseGraphOptimizer, ChiSquarePerDegreeOfFreedomReportsTheInformationCalibration) {
  SyntheticPoseGraphOptions o = SmallRing();
  o.num_nodes = 400;
  o.loop_every = 1;
  o.drift_yaw_deg = 0;  // the noise alone: the fit reaches its optimum
  o.drift_log_scale = 0;
  SyntheticPoseGraph s = MakeSyntheticPoseGraph(o);
  const PoseGraphSummary calibrated = OptimizePoseGraph(PoseGraphOptions{}, &s.graph);
  ASSERT_FALSE(calibrated.edge_stats.empty());
  const double expected = calibrated.expected_chi2_per_dof;
  EXPECT_NEAR(expected, 1.0 - 399.0 / (399 + 360), 1e-9);
  double total = 0;
  int edges = 0;
  for (const PoseGraphEdgeStats& st : calibrated.edge_stats) {
    total += st.chi2_per_dof_after * st.count;
    edges += st.count;
  }
  EXPECT_NEAR(total / edges, expected, 0.25 * expected) << calibrated.FullReport();
  EXPECT_THAT(calibrated.FullReport(), HasSubstr("calibration: chi-square per degree of freedom"));

  // The same measurements claiming four times the certainty (started at the
  // optimum, which does not move: the weights scale uniformly).
  PoseGraph scaled;
  for (const PoseGraphNode& n : s.graph.nodes()) scaled.AddNode(n);
  for (PoseGraphEdge e : s.graph.edges()) {
    e.information *= 4.0;
    scaled.AddEdge(e);
  }
  PoseGraphOptions plain;
  plain.loss = "none";
  const PoseGraphSummary overconfident = OptimizePoseGraph(plain, &scaled);
  double total4 = 0;
  for (const PoseGraphEdgeStats& st : overconfident.edge_stats) total4 += st.chi2_per_dof_after * st.count;
  EXPECT_NEAR(total4 / edges / expected, 4.0, 1.0) << overconfident.FullReport();
}

}  // namespace
}  // namespace magist3r

namespace magist3r {
namespace {

// The variance factor per edge type (chi-square over the redundancy the fit
// leaves each type): about 1 with the generator's informations; loops that
// claim ten times the certainty they have read about 10, the chain about 1.
TEST(PoseGraphOptimizer, VarianceFactorsFindTheEdgeTypeWhoseInformationIsWrong) {
  SyntheticPoseGraphOptions o = SmallRing();
  o.num_nodes = 300;
  o.loop_every = 1;
  o.drift_yaw_deg = 0;
  o.drift_log_scale = 0;
  o.seed = 5;
  PoseGraphOptions options;
  options.calibration_report = true;
  auto factors = [&](const PoseGraphSummary& s) {
    std::map<PoseGraphEdgeType, double> f;
    for (const PoseGraphEdgeStats& st : s.edge_stats) {
      EXPECT_GT(st.inliers, 0);
      EXPECT_GT(st.redundancy, 0);
      EXPECT_LT(st.redundancy, 7.0 * st.inliers);
      f[st.type] = st.variance_factor;
    }
    return f;
  };
  SyntheticPoseGraph calibrated = MakeSyntheticPoseGraph(o);
  const PoseGraphSummary a = OptimizePoseGraph(options, &calibrated.graph);
  auto fa = factors(a);
  ASSERT_EQ(fa.size(), 2u);
  EXPECT_NEAR(fa[PoseGraphEdgeType::kIntraAgentMerge], 1.0, 0.2) << a.FullReport();
  EXPECT_NEAR(fa[PoseGraphEdgeType::kIntraAgentLoop], 1.0, 0.2) << a.FullReport();
  // The redundancies add up to what the fit leaves: 7 (edges - variable nodes).
  double total = 0;
  for (const PoseGraphEdgeStats& st : a.edge_stats) total += st.redundancy;
  EXPECT_NEAR(total, 7.0 * (a.num_edges - a.num_variable_nodes), 0.5);

  // The same measurements, loops ten times too confident, started from the
  // calibrated solution.
  PoseGraph scaled;
  for (const PoseGraphNode& n : calibrated.graph.nodes()) scaled.AddNode(n);
  for (PoseGraphEdge e : calibrated.graph.edges()) {
    if (e.type == PoseGraphEdgeType::kIntraAgentLoop) e.information *= 10.0;
    scaled.AddEdge(e);
  }
  options.loss = "none";  // ten-fold residuals must not turn into outliers
  options.loss_scale = 1e6;
  const PoseGraphSummary b = OptimizePoseGraph(options, &scaled);
  auto fb = factors(b);
  // One pass sees the miscalibration (the loops' factor well above the
  // chain's) but under-reads it: the wrong weights shape the fit it is
  // measured on.
  EXPECT_GT(fb[PoseGraphEdgeType::kIntraAgentLoop], 2.0 * fb[PoseGraphEdgeType::kIntraAgentMerge]) << b.FullReport();
  // Iterated (variance component estimation) it finds the factor of ten.
  const InformationCalibration c = CalibrateInformation(options, &scaled, 10, 0.02);
  const double loop = c.factors[static_cast<int>(PoseGraphEdgeType::kIntraAgentLoop)];
  const double chain = c.factors[static_cast<int>(PoseGraphEdgeType::kIntraAgentMerge)];
  EXPECT_NEAR(loop / chain, 10.0, 2.5) << c.last.FullReport();
  EXPECT_NEAR(chain, 1.0, 0.3) << c.last.FullReport();

  PoseGraphOptions off;
  SyntheticPoseGraph plain = MakeSyntheticPoseGraph(o);
  for (const PoseGraphEdgeStats& st : OptimizePoseGraph(off, &plain.graph).edge_stats)
    EXPECT_EQ(st.variance_factor, -1);
}

}  // namespace
}  // namespace magist3r

namespace magist3r {
namespace {

// A chain without loops is fitted exactly: no redundancy, no factor, and the
// calibration leaves its informations alone. (On a generated office run, a
// merge type with chi-square 5e-26 over a redundancy just above the old
// threshold of 1e-6 had its informations multiplied by 1e9; this chain does
// not reproduce that case, it checks the rule.)
TEST(PoseGraphOptimizer, AChainWithoutRedundancyGetsNoVarianceFactor) {
  SyntheticPoseGraphOptions o = SmallRing();
  o.num_nodes = 30;
  o.nodes_per_lap = 40;  // less than one lap: no loop edges
  SyntheticPoseGraph s = MakeSyntheticPoseGraph(o);
  PoseGraphOptions options;
  const Matrix7d before = s.graph.edge(0).information;
  const InformationCalibration c = CalibrateInformation(options, &s.graph);
  ASSERT_EQ(c.last.edge_stats.size(), 1u);
  EXPECT_EQ(c.last.edge_stats[0].variance_factor, -1);
  EXPECT_EQ(c.factors[static_cast<int>(PoseGraphEdgeType::kIntraAgentMerge)], 1.0);
  EXPECT_EQ(c.rounds, 1);
  EXPECT_TRUE(s.graph.edge(0).information.isApprox(before));
}

}  // namespace
}  // namespace magist3r
