// Levenberg-Marquardt on a PoseGraph (Ceres), with a robust loss per edge.
//
//   PoseGraphOptions options;            // defaults: Huber, sparse Cholesky
//   options.loss = "cauchy";
//   PoseGraphSummary summary = OptimizePoseGraph(options, &graph);
//   MAGIST3R_LOG(INFO) << summary.FullReport();
//
// Gauge: every connected component that holds no fixed node gets its smallest
// node fixed for the solve (reported in PoseGraphSummary::gauge_nodes; the
// node's own `fixed` flag is left as it was). Components are never tied
// together: nodes without a path to a fixed node keep their own frame.
#pragma once

#include <array>
#include <string>
#include <vector>

#include "magist3r/backend/pose_graph.h"

namespace magist3r {

struct PoseGraphOptions {
  // Most Levenberg-Marquardt iterations (>= 1).
  int max_iterations = 100;
  // Stop when a step decreases the cost by less than this fraction (>= 0).
  double function_tolerance = 1e-8;
  // Stop when the max-norm of the projected gradient is below this (>= 0).
  double gradient_tolerance = 1e-10;
  // Stop when a step is smaller than this relative to the parameters (>= 0).
  double parameter_tolerance = 1e-8;
  // Robust loss on each edge's whitened residual (its Mahalanobis norm):
  // "none", "huber" or "cauchy".
  std::string loss = "huber";
  // Where the loss starts to down-weight, in whitened units (> 0). The
  // default is the square root of the 95% quantile of chi-square with 7
  // degrees of freedom, so residuals that fit their information are left
  // as plain least squares.
  double loss_scale = 3.75;
  // Ceres linear solver: "sparse_normal_cholesky", "dense_normal_cholesky",
  // "dense_qr" or "cgnr" (conjugate gradients, Jacobi preconditioner).
  std::string linear_solver = "sparse_normal_cholesky";
  // Sparse library for sparse_normal_cholesky: "auto" (SuiteSparse when
  // Ceres was built with it, as Debian 12's is, else Eigen's sparse
  // Cholesky; the summary names the one used), "suite_sparse" or
  // "eigen_sparse" (an error where Ceres lacks it).
  std::string sparse_library = "auto";
  // Threads for Jacobian evaluation and the linear solver (>= 1).
  int num_threads = 1;
  // SE(3) graph: every node is metric (scale held) whatever its own flag.
  bool metric = false;
  // Print Ceres' per-iteration progress to stdout and the full report to
  // the log.
  bool verbose = false;
  // After the solve, each edge type's redundancy (the degrees of freedom its
  // residuals keep once the poses are fitted) and variance factor (chi-square
  // over redundancy: 1 when the informations are right). Costs one sparse
  // factorisation and a solve per node: off for the optimisations while a
  // map grows, on for a final one. Skipped (factor -1) above
  // calibration_max_nodes variable nodes.
  bool calibration_report = false;
  int calibration_max_nodes = 2000;

  // Throws magist3r::Error naming the first bad field.
  void Check() const;
};

// Residual statistics of the edges of one type, at the initial and the final
// poses. "Whitened" is the norm of L * Log(meas^-1 T_t^-1 T_s), L^T L = information.
struct PoseGraphEdgeStats {
  PoseGraphEdgeType type = PoseGraphEdgeType::kIntraAgentMerge;
  int count = 0;
  double whitened_rms_before = 0, whitened_rms_after = 0;
  double whitened_max_before = 0, whitened_max_after = 0;
  // Edges whose whitened norm exceeds options.loss_scale (the robust loss
  // down-weights them; counted for "none" too).
  int above_loss_scale_before = 0, above_loss_scale_after = 0;
  // RMS rotation angle of the residual, degrees.
  double rotation_deg_rms_before = 0, rotation_deg_rms_after = 0;
  // RMS |log scale| of the residual.
  double log_scale_rms_before = 0, log_scale_rms_after = 0;
  // Calibration of the information matrices: the mean squared whitened
  // residual per degree of freedom (7) after optimisation. Calibrated
  // informations give PoseGraphSummary::expected_chi2_per_dof; larger means
  // the edges of this type claim more certainty than they have.
  double chi2_per_dof_after = 0;
  // With PoseGraphOptions::calibration_report, over the edges within the
  // loss scale after optimisation (the robust loss's inliers): how many, the
  // sum of their chi-square, the sum of their redundancies (7 - the trace of
  // the edge's hat matrix: what a least-squares fit leaves of its degrees of
  // freedom), and the variance factor chi-square / redundancy: 1 when this
  // type's informations are right, k when they claim k times the certainty
  // they have (scale them by 1 / k). -1: not computed, or the type has less
  // than 7 degrees of redundancy (a chain the fit satisfies exactly).
  int inliers = 0;
  double chi2_inliers = 0;
  double redundancy = -1;
  double variance_factor = -1;
};

struct PoseGraphSummary {
  int num_nodes = 0;
  int num_edges = 0;
  int num_fixed_nodes = 0;     // fixed by the caller
  int num_metric_nodes = 0;    // scale held
  int num_variable_nodes = 0;  // optimised (in an edge, not fixed, not a gauge)
  PoseGraphComponents components;
  // Per component: does it hold a node the caller fixed?
  std::vector<bool> component_anchored;
  // Per node: is it connected (through edges) to a node the caller fixed?
  std::vector<bool> node_anchored;
  // The nodes fixed automatically, one per component with edges and no
  // fixed node.
  std::vector<int> gauge_nodes;

  // Ceres cost, 0.5 * sum of the robustified squared whitened residuals.
  double initial_cost = 0;
  double final_cost = 0;
  int iterations = 0;  // successful and unsuccessful steps
  int successful_iterations = 0;
  double seconds = 0;         // whole call, including the statistics
  double solver_seconds = 0;  // Ceres Solve alone
  // "CONVERGENCE", "NO_CONVERGENCE", "FAILURE", "USER_SUCCESS",
  // "USER_FAILURE", or "NO_EDGES" (nothing to solve, no Ceres call).
  std::string termination;
  std::string message;  // Ceres' reason for stopping
  // False when Ceres failed; the poses are then left unchanged.
  bool usable = false;
  std::string linear_solver;  // e.g. "SPARSE_NORMAL_CHOLESKY (SUITE_SPARSE)"
  std::string loss;           // e.g. "huber(3.75)"
  // One entry per edge type present in the graph, in enum order.
  std::vector<PoseGraphEdgeStats> edge_stats;
  // What a least-squares fit leaves of chi-square per degree of freedom when
  // the informations are right: 1 - (optimised parameters) / (residuals),
  // i.e. 1 - num_variable_nodes / num_edges (7 per node, 7 per edge).
  double expected_chi2_per_dof = 0;

  // One line: nodes, edges, cost before/after, iterations, time, termination.
  std::string BriefReport() const;
  // Several lines: the brief report, gauge and components, and a table of
  // the per-type residual statistics before and after.
  std::string FullReport() const;
};

// Optimises the poses of `graph` in place (fixed nodes and gauge nodes do
// not move; metric nodes keep their scale). Throws magist3r::Error for bad
// options (options.Check()) or a sparse library that Ceres lacks.
PoseGraphSummary OptimizePoseGraph(const PoseGraphOptions& options, PoseGraph* graph);

// A local solve for a graph that grows: the nodes nearest (in edges, breadth
// first) to `seeds` are optimised, at most max_free_nodes of them, with their
// other neighbours held where they are and the rest of the graph left out.
// The cost stays bounded as the graph grows; what lies beyond the window
// waits for the next full solve (the map server's final one). With
// max_free_nodes >= the nodes reachable from the seeds this is the full
// solve of their components. The summary is the sub-problem's
// (num_nodes = free + held nodes).
struct LocalSolve {
  PoseGraphSummary summary;
  int free_nodes = 0;  // optimised
  int held_nodes = 0;  // neighbours of the window, held
};
LocalSolve OptimizePoseGraphLocally(const PoseGraphOptions& options, PoseGraph* graph,
                                    const std::vector<int>& seeds, int max_free_nodes);

// Variance component estimation (Foerstner): optimises with the calibration
// report, divides each edge type's informations by its variance factor, and
// repeats `rounds` times or until every factor is within `tolerance` of 1.
// Leaves the graph optimised with the rescaled informations. `factors` per
// edge type (enum order) is the product of the rounds' factors: what that
// type's informations were overconfident by (1: right; 0 where the graph has
// no edge of the type). Factors are clamped to [1e-3, 1e3] per round.
struct InformationCalibration {
  std::array<double, kNumPoseGraphEdgeTypes> factors{};
  int rounds = 0;
  PoseGraphSummary last;
};
InformationCalibration CalibrateInformation(const PoseGraphOptions& options, PoseGraph* graph, int rounds = 5,
                                            double tolerance = 0.05);

// Whitened residual norm of every edge at the graph's current poses.
std::vector<double> WhitenedEdgeResiduals(const PoseGraph& graph);

}  // namespace magist3r
