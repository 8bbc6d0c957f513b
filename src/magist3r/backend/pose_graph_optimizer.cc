#include "magist3r/backend/pose_graph_optimizer.h"

#include <ceres/loss_function.h>
#include <ceres/problem.h>
#include <ceres/solver.h>
#include <ceres/types.h>

#include <Eigen/SparseCholesky>
#include <Eigen/SparseCore>

#include <algorithm>
#include <array>
#include <cmath>
#include <deque>
#include <iomanip>
#include <memory>
#include <sstream>

#include "magist3r/backend/sim3_edge_cost.h"
#include "magist3r/backend/sim3_manifold.h"
#include "magist3r/util/check.h"
#include "magist3r/util/logging.h"
#include "magist3r/util/timer.h"

namespace magist3r {
namespace {

constexpr double kRadToDeg = 180.0 / M_PI;
// Redundancy (degrees of freedom) an edge type needs before its variance
// factor is reported: one edge's worth.
constexpr double kMinRedundancy = 7.0;

bool OneOf(const std::string& value, std::initializer_list<const char*> allowed) {
  return std::any_of(allowed.begin(), allowed.end(), [&](const char* a) { return value == a; });
}

ceres::LinearSolverType ToLinearSolver(const std::string& name) {
  if (name == "sparse_normal_cholesky") return ceres::SPARSE_NORMAL_CHOLESKY;
  if (name == "dense_normal_cholesky") return ceres::DENSE_NORMAL_CHOLESKY;
  if (name == "dense_qr") return ceres::DENSE_QR;
  return ceres::CGNR;
}

ceres::SparseLinearAlgebraLibraryType ToSparseLibrary(const std::string& name) {
  if (name == "suite_sparse") return ceres::SUITE_SPARSE;
  if (name == "eigen_sparse") return ceres::EIGEN_SPARSE;
  // auto
  if (ceres::IsSparseLinearAlgebraLibraryTypeAvailable(ceres::SUITE_SPARSE)) {
    return ceres::SUITE_SPARSE;
  }
  return ceres::EIGEN_SPARSE;
}

struct EdgeResidual {
  double whitened = 0;   // |L e|
  double rotation = 0;   // |phi|, radians
  double log_scale = 0;  // |sigma|
};

std::vector<EdgeResidual> ComputeResiduals(const PoseGraph& graph,
                                           const std::vector<Matrix7d>& sqrt_info) {
  std::vector<EdgeResidual> out(graph.NumEdges());
  for (int i = 0; i < graph.NumEdges(); ++i) {
    const PoseGraphEdge& e = graph.edge(i);
    const Vector7d r = Sim3EdgeError(graph.WorldFromNode(e.target), graph.WorldFromNode(e.source),
                                     e.target_from_source);
    out[i].whitened = (sqrt_info[i] * r).norm();
    out[i].rotation = r.segment<3>(3).norm();
    out[i].log_scale = std::abs(r(6));
  }
  return out;
}

std::vector<PoseGraphEdgeStats> EdgeStats(const PoseGraph& graph,
                                          const std::vector<EdgeResidual>& before,
                                          const std::vector<EdgeResidual>& after,
                                          double loss_scale) {
  std::array<PoseGraphEdgeStats, kNumPoseGraphEdgeTypes> s{};
  for (int t = 0; t < kNumPoseGraphEdgeTypes; ++t) s[t].type = static_cast<PoseGraphEdgeType>(t);
  for (int i = 0; i < graph.NumEdges(); ++i) {
    PoseGraphEdgeStats& st = s[static_cast<int>(graph.edge(i).type)];
    const EdgeResidual &b = before[i], &a = after[i];
    st.count += 1;
    st.whitened_rms_before += b.whitened * b.whitened;
    st.whitened_rms_after += a.whitened * a.whitened;
    st.whitened_max_before = std::max(st.whitened_max_before, b.whitened);
    st.whitened_max_after = std::max(st.whitened_max_after, a.whitened);
    st.above_loss_scale_before += b.whitened > loss_scale ? 1 : 0;
    st.above_loss_scale_after += a.whitened > loss_scale ? 1 : 0;
    st.rotation_deg_rms_before += b.rotation * b.rotation;
    st.rotation_deg_rms_after += a.rotation * a.rotation;
    st.log_scale_rms_before += b.log_scale * b.log_scale;
    st.log_scale_rms_after += a.log_scale * a.log_scale;
  }
  std::vector<PoseGraphEdgeStats> out;
  for (PoseGraphEdgeStats& st : s) {
    if (st.count == 0) continue;
    const double n = st.count;
    st.chi2_per_dof_after = st.whitened_rms_after / n / 7.0;
    st.whitened_rms_before = std::sqrt(st.whitened_rms_before / n);
    st.whitened_rms_after = std::sqrt(st.whitened_rms_after / n);
    st.rotation_deg_rms_before = std::sqrt(st.rotation_deg_rms_before / n) * kRadToDeg;
    st.rotation_deg_rms_after = std::sqrt(st.rotation_deg_rms_after / n) * kRadToDeg;
    st.log_scale_rms_before = std::sqrt(st.log_scale_rms_before / n);
    st.log_scale_rms_after = std::sqrt(st.log_scale_rms_after / n);
    out.push_back(st);
  }
  return out;
}

// Redundancy and variance factor per edge type (PoseGraphEdgeStats): the
// whitened Jacobian J at the solution (no robust loss), H = J^T J, and per
// edge r_e = 7 - tr(J_e H^-1 J_e^T), with H^-1 formed only on the blocks of
// the edge's two nodes (a sparse LDLT and one solve per variable node).
void ComputeCalibration(ceres::Problem& problem, const std::vector<ceres::ResidualBlockId>& residual_blocks,
                        const std::vector<double*>& variable_blocks, const std::vector<int>& block_of_node,
                        const PoseGraph& graph, const std::vector<EdgeResidual>& after, double loss_scale,
                        std::vector<PoseGraphEdgeStats>* stats) {
  ceres::Problem::EvaluateOptions eo;
  eo.apply_loss_function = false;
  eo.residual_blocks = residual_blocks;
  eo.parameter_blocks = variable_blocks;
  ceres::CRSMatrix crs;
  double cost = 0;
  if (!problem.Evaluate(eo, &cost, nullptr, nullptr, &crs)) return;
  const int rows = crs.num_rows, cols = crs.num_cols;
  std::vector<Eigen::Triplet<double>> trip;
  trip.reserve(crs.values.size());
  for (int r = 0; r < rows; ++r)
    for (int k = crs.rows[r]; k < crs.rows[r + 1]; ++k) trip.emplace_back(r, crs.cols[k], crs.values[k]);
  Eigen::SparseMatrix<double> J(rows, cols);
  J.setFromTriplets(trip.begin(), trip.end());
  Eigen::SparseMatrix<double> H = J.transpose() * J;
  // A tiny ridge keeps directions no edge constrains (a metric node's scale)
  // from making H singular; it changes no constrained direction measurably.
  double trace = 0;
  for (int i = 0; i < cols; ++i) trace += H.coeff(i, i);
  const double ridge = 1e-12 * (trace > 0 ? trace / std::max(cols, 1) : 1.0);
  for (int i = 0; i < cols; ++i) H.coeffRef(i, i) += ridge;
  Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> ldlt(H);
  if (ldlt.info() != Eigen::Success) return;
  // Column offset and size of each variable block.
  std::vector<int> offset(variable_blocks.size()), size(variable_blocks.size());
  for (std::size_t b = 0, o = 0; b < variable_blocks.size(); ++b) {
    offset[b] = static_cast<int>(o);
    size[b] = problem.ParameterBlockTangentSize(variable_blocks[b]);
    o += size[b];
  }
  const int m = graph.NumEdges();
  // Per edge, the columns S_e (its variable nodes' blocks) and H^-1[S_e, S_e].
  std::vector<std::vector<int>> S(m);
  std::vector<Eigen::MatrixXd> Hinv(m);
  std::vector<std::vector<int>> edges_of_block(variable_blocks.size());
  for (int e = 0; e < m; ++e) {
    for (int node : {graph.edge(e).target, graph.edge(e).source}) {
      const int b = block_of_node[node];
      if (b < 0 || (!edges_of_block[b].empty() && edges_of_block[b].back() == e)) continue;
      for (int k = 0; k < size[b]; ++k) S[e].push_back(offset[b] + k);
      edges_of_block[b].push_back(e);
    }
    Hinv[e] = Eigen::MatrixXd::Zero(S[e].size(), S[e].size());
  }
  for (std::size_t b = 0; b < variable_blocks.size(); ++b) {
    if (edges_of_block[b].empty()) continue;
    Eigen::MatrixXd E = Eigen::MatrixXd::Zero(cols, size[b]);
    for (int k = 0; k < size[b]; ++k) E(offset[b] + k, k) = 1.0;
    const Eigen::MatrixXd X = ldlt.solve(E);  // H^-1[:, block b]
    for (int e : edges_of_block[b]) {
      for (std::size_t j = 0; j < S[e].size(); ++j) {
        const int col = S[e][j];
        if (col < offset[b] || col >= offset[b] + size[b]) continue;
        for (std::size_t i = 0; i < S[e].size(); ++i) Hinv[e](i, j) = X(S[e][i], col - offset[b]);
      }
    }
  }
  std::array<double, kNumPoseGraphEdgeTypes> chi2{}, redundancy{};
  std::array<int, kNumPoseGraphEdgeTypes> inliers{};
  for (int e = 0; e < m; ++e) {
    if (!(after[e].whitened <= loss_scale)) continue;  // outliers (and non-finite) left out
    Eigen::MatrixXd Je = Eigen::MatrixXd::Zero(7, S[e].size());
    for (int r = 0; r < 7; ++r)
      for (std::size_t j = 0; j < S[e].size(); ++j) Je(r, j) = J.coeff(7 * e + r, S[e][j]);
    const double leverage = S[e].empty() ? 0.0 : (Je * Hinv[e] * Je.transpose()).trace();
    const int t = static_cast<int>(graph.edge(e).type);
    chi2[t] += after[e].whitened * after[e].whitened;
    redundancy[t] += std::max(0.0, 7.0 - leverage);
    inliers[t] += 1;
  }
  for (PoseGraphEdgeStats& st : *stats) {
    const int t = static_cast<int>(st.type);
    st.inliers = inliers[t];
    st.chi2_inliers = chi2[t];
    st.redundancy = redundancy[t];
    // A type whose edges the fit can satisfy exactly (a chain without loops
    // leaves no redundancy) says nothing about its informations.
    st.variance_factor = redundancy[t] >= kMinRedundancy ? chi2[t] / redundancy[t] : -1;
  }
}

std::string LossName(const PoseGraphOptions& o) {
  if (o.loss == "none") return "none";
  std::ostringstream os;
  os << o.loss << "(" << o.loss_scale << ")";
  return os.str();
}

}  // namespace

void PoseGraphOptions::Check() const {
  MAGIST3R_REQUIRE(max_iterations >= 1, "PoseGraphOptions.max_iterations must be >= 1, got ",
                   max_iterations);
  MAGIST3R_REQUIRE(std::isfinite(function_tolerance) && function_tolerance >= 0,
                   "PoseGraphOptions.function_tolerance must be finite and >= 0, got ",
                   function_tolerance);
  MAGIST3R_REQUIRE(std::isfinite(gradient_tolerance) && gradient_tolerance >= 0,
                   "PoseGraphOptions.gradient_tolerance must be finite and >= 0, got ",
                   gradient_tolerance);
  MAGIST3R_REQUIRE(std::isfinite(parameter_tolerance) && parameter_tolerance >= 0,
                   "PoseGraphOptions.parameter_tolerance must be finite and >= 0, got ",
                   parameter_tolerance);
  MAGIST3R_REQUIRE(OneOf(loss, {"none", "huber", "cauchy"}), "PoseGraphOptions.loss must be ",
                   "none, huber or cauchy, got '", loss, "'");
  MAGIST3R_REQUIRE(std::isfinite(loss_scale) && loss_scale > 0,
                   "PoseGraphOptions.loss_scale must be finite and > 0, got ", loss_scale);
  MAGIST3R_REQUIRE(
      OneOf(linear_solver, {"sparse_normal_cholesky", "dense_normal_cholesky", "dense_qr", "cgnr"}),
      "PoseGraphOptions.linear_solver must be sparse_normal_cholesky, dense_normal_cholesky, ",
      "dense_qr or cgnr, got '", linear_solver, "'");
  MAGIST3R_REQUIRE(OneOf(sparse_library, {"auto", "suite_sparse", "eigen_sparse"}),
                   "PoseGraphOptions.sparse_library must be auto, suite_sparse or eigen_sparse, ",
                   "got '", sparse_library, "'");
  MAGIST3R_REQUIRE(calibration_max_nodes >= 0, "PoseGraphOptions.calibration_max_nodes must be >= 0, got ",
                   calibration_max_nodes);
  MAGIST3R_REQUIRE(num_threads >= 1, "PoseGraphOptions.num_threads must be >= 1, got ",
                   num_threads);
}

std::vector<double> WhitenedEdgeResiduals(const PoseGraph& graph) {
  std::vector<Matrix7d> sqrt_info(graph.NumEdges());
  for (int i = 0; i < graph.NumEdges(); ++i)
    sqrt_info[i] = SqrtInformation(graph.edge(i).information);
  std::vector<double> out;
  for (const EdgeResidual& r : ComputeResiduals(graph, sqrt_info)) out.push_back(r.whitened);
  return out;
}

PoseGraphSummary OptimizePoseGraph(const PoseGraphOptions& options, PoseGraph* graph) {
  MAGIST3R_CHECK(graph != nullptr);
  options.Check();
  const Timer timer;
  PoseGraphSummary summary;
  const int n = graph->NumNodes();
  summary.num_nodes = n;
  summary.num_edges = graph->NumEdges();
  summary.loss = LossName(options);

  // Components, anchoring and gauge.
  summary.components = graph->ConnectedComponents();
  const PoseGraphComponents& comps = summary.components;
  summary.component_anchored.assign(comps.NumComponents(), false);
  std::vector<int> edges_in_component(comps.NumComponents(), 0);
  for (const PoseGraphEdge& e : graph->edges())
    ++edges_in_component[comps.component_of_node[e.target]];
  for (int i = 0; i < n; ++i) {
    const PoseGraphNode& node = graph->node(i);
    summary.num_fixed_nodes += node.fixed ? 1 : 0;
    summary.num_metric_nodes += (node.metric || options.metric) ? 1 : 0;
    if (node.fixed) summary.component_anchored[comps.component_of_node[i]] = true;
  }
  std::vector<bool> held(n, false);
  for (int i = 0; i < n; ++i) held[i] = graph->node(i).fixed;
  for (int c = 0; c < comps.NumComponents(); ++c) {
    if (summary.component_anchored[c] || edges_in_component[c] == 0) continue;
    const int gauge = comps.nodes[c].front();
    summary.gauge_nodes.push_back(gauge);
    held[gauge] = true;
  }
  summary.node_anchored.resize(n);
  for (int i = 0; i < n; ++i) {
    summary.node_anchored[i] = summary.component_anchored[comps.component_of_node[i]];
  }

  std::vector<Matrix7d> sqrt_info(graph->NumEdges());
  for (int i = 0; i < graph->NumEdges(); ++i) {
    sqrt_info[i] = SqrtInformation(graph->edge(i).information);
  }
  const std::vector<EdgeResidual> before = ComputeResiduals(*graph, sqrt_info);

  if (graph->NumEdges() == 0) {
    summary.termination = "NO_EDGES";
    summary.message = "the graph has no edges";
    summary.usable = true;
    summary.linear_solver = "none";
    summary.seconds = timer.Seconds();
    return summary;
  }

  // Parameters and problem.
  std::vector<std::array<double, kSim3ParameterSize>> params(n);
  for (int i = 0; i < n; ++i) Sim3ToParameters(graph->WorldFromNode(i), params[i].data());
  Sim3Manifold sim3_manifold(/*fixed_scale=*/false);
  Sim3Manifold se3_manifold(/*fixed_scale=*/true);
  std::unique_ptr<ceres::LossFunction> loss;
  if (options.loss == "huber") loss = std::make_unique<ceres::HuberLoss>(options.loss_scale);
  if (options.loss == "cauchy") loss = std::make_unique<ceres::CauchyLoss>(options.loss_scale);

  ceres::Problem::Options problem_options;
  problem_options.manifold_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  problem_options.loss_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  problem_options.cost_function_ownership = ceres::TAKE_OWNERSHIP;
  ceres::Problem problem(problem_options);
  std::vector<bool> in_problem(n, false);
  std::vector<ceres::ResidualBlockId> residual_blocks;
  for (int i = 0; i < graph->NumEdges(); ++i) {
    const PoseGraphEdge& e = graph->edge(i);
    residual_blocks.push_back(problem.AddResidualBlock(new Sim3EdgeCost(e.target_from_source, sqrt_info[i]), loss.get(),
                             params[e.target].data(), params[e.source].data()));
    in_problem[e.target] = in_problem[e.source] = true;
  }
  std::vector<double*> variable_blocks;
  std::vector<int> block_of_node(n, -1);
  for (int i = 0; i < n; ++i) {
    if (!in_problem[i]) continue;
    const bool metric = options.metric || graph->node(i).metric;
    problem.SetManifold(params[i].data(), metric ? &se3_manifold : &sim3_manifold);
    if (held[i]) {
      problem.SetParameterBlockConstant(params[i].data());
    } else {
      ++summary.num_variable_nodes;
      block_of_node[i] = static_cast<int>(variable_blocks.size());
      variable_blocks.push_back(params[i].data());
    }
  }

  ceres::Solver::Options solver_options;
  solver_options.minimizer_type = ceres::TRUST_REGION;
  solver_options.trust_region_strategy_type = ceres::LEVENBERG_MARQUARDT;
  solver_options.linear_solver_type = ToLinearSolver(options.linear_solver);
  if (solver_options.linear_solver_type == ceres::SPARSE_NORMAL_CHOLESKY) {
    const ceres::SparseLinearAlgebraLibraryType lib = ToSparseLibrary(options.sparse_library);
    MAGIST3R_REQUIRE(ceres::IsSparseLinearAlgebraLibraryTypeAvailable(lib),
                     "PoseGraphOptions.sparse_library: Ceres was built without ",
                     ceres::SparseLinearAlgebraLibraryTypeToString(lib));
    solver_options.sparse_linear_algebra_library_type = lib;
    summary.linear_solver =
        StrCat(ceres::LinearSolverTypeToString(solver_options.linear_solver_type), " (",
               ceres::SparseLinearAlgebraLibraryTypeToString(lib), ")");
  } else {
    if (solver_options.linear_solver_type == ceres::CGNR) {
      solver_options.preconditioner_type = ceres::JACOBI;
    }
    summary.linear_solver = ceres::LinearSolverTypeToString(solver_options.linear_solver_type);
  }
  solver_options.max_num_iterations = options.max_iterations;
  solver_options.function_tolerance = options.function_tolerance;
  solver_options.gradient_tolerance = options.gradient_tolerance;
  solver_options.parameter_tolerance = options.parameter_tolerance;
  solver_options.num_threads = options.num_threads;
  solver_options.minimizer_progress_to_stdout = options.verbose;
  solver_options.logging_type = options.verbose ? ceres::PER_MINIMIZER_ITERATION : ceres::SILENT;
  std::string why;
  MAGIST3R_CHECK(solver_options.IsValid(&why), "invalid Ceres options: ", why);

  ceres::Solver::Summary ceres_summary;
  const Timer solve_timer;
  ceres::Solve(solver_options, &problem, &ceres_summary);
  summary.solver_seconds = solve_timer.Seconds();
  summary.initial_cost = ceres_summary.initial_cost;
  summary.final_cost = ceres_summary.final_cost;
  summary.iterations = ceres_summary.num_successful_steps + ceres_summary.num_unsuccessful_steps;
  summary.successful_iterations = ceres_summary.num_successful_steps;
  summary.termination = ceres::TerminationTypeToString(ceres_summary.termination_type);
  summary.message = ceres_summary.message;
  summary.usable = ceres_summary.IsSolutionUsable();
  if (options.verbose) {
    MAGIST3R_LOG(INFO) << ceres_summary.FullReport();
  }

  if (summary.usable) {
    for (int i = 0; i < n; ++i) {
      if (!in_problem[i] || held[i]) continue;
      Sim3d t = Sim3FromParameters(params[i].data());
      // A metric node's scale is exactly its old one.
      if (options.metric || graph->node(i).metric) t.scale = graph->WorldFromNode(i).scale;
      graph->SetWorldFromNode(i, t);
    }
  }
  const std::vector<EdgeResidual> after = ComputeResiduals(*graph, sqrt_info);
  summary.edge_stats = EdgeStats(*graph, before, after, options.loss_scale);
  if (options.calibration_report && summary.usable && !variable_blocks.empty() &&
      summary.num_variable_nodes <= options.calibration_max_nodes) {
    // The parameters hold the solution (Ceres left them there).
    ComputeCalibration(problem, residual_blocks, variable_blocks, block_of_node, *graph, after,
                       options.loss_scale, &summary.edge_stats);
  }
  if (summary.num_edges > 0)
    summary.expected_chi2_per_dof =
        std::max(0.0, 1.0 - static_cast<double>(summary.num_variable_nodes) / summary.num_edges);
  summary.seconds = timer.Seconds();
  if (options.verbose) {
    MAGIST3R_LOG(INFO) << summary.FullReport();
  }
  return summary;
}

InformationCalibration CalibrateInformation(const PoseGraphOptions& options, PoseGraph* graph, int rounds,
                                            double tolerance) {
  MAGIST3R_CHECK(graph != nullptr && rounds >= 1);
  InformationCalibration out;
  out.factors.fill(0.0);
  for (const PoseGraphEdge& e : graph->edges()) out.factors[static_cast<int>(e.type)] = 1.0;
  PoseGraphOptions o = options;
  o.calibration_report = true;
  for (int round = 0; round < rounds; ++round) {
    out.last = OptimizePoseGraph(o, graph);
    out.rounds = round + 1;
    std::array<double, kNumPoseGraphEdgeTypes> f;
    f.fill(1.0);
    bool done = true;
    for (const PoseGraphEdgeStats& st : out.last.edge_stats) {
      if (st.variance_factor <= 0) continue;  // not computed, or no redundancy
      f[static_cast<int>(st.type)] = std::clamp(st.variance_factor, 1e-3, 1e3);
      done = done && std::abs(st.variance_factor - 1.0) <= tolerance;
    }
    if (done) break;
    for (int i = 0; i < graph->NumEdges(); ++i) {
      const int t = static_cast<int>(graph->edge(i).type);
      graph->ScaleEdgeInformation(i, 1.0 / f[t]);
    }
    for (int t = 0; t < kNumPoseGraphEdgeTypes; ++t) out.factors[t] *= f[t];
  }
  return out;
}

std::string PoseGraphSummary::BriefReport() const {
  std::ostringstream os;
  os << "pose graph: " << num_nodes << " nodes, " << num_edges << " edges, cost "
     << std::setprecision(6) << initial_cost << " -> " << final_cost << ", " << iterations
     << " iterations, " << std::fixed << std::setprecision(3) << seconds << " s, " << termination;
  return os.str();
}

std::string PoseGraphSummary::FullReport() const {
  std::ostringstream os;
  os << BriefReport() << "\n";
  os << "  nodes: " << num_variable_nodes << " optimised, " << num_fixed_nodes << " fixed, "
     << gauge_nodes.size() << " gauge, " << num_metric_nodes << " metric (SE(3))\n";
  int anchored = 0;
  for (const bool a : component_anchored) anchored += a ? 1 : 0;
  os << "  components: " << components.NumComponents() << " (" << anchored
     << " anchored to a fixed node)";
  if (!gauge_nodes.empty()) {
    os << "; gauge nodes:";
    for (const int g : gauge_nodes) os << " " << g;
  }
  os << "\n";
  os << "  solver: Levenberg-Marquardt, " << linear_solver << ", loss " << loss << ", "
     << successful_iterations << " successful steps, " << std::fixed << std::setprecision(3)
     << solver_seconds << " s in Ceres\n";
  os << "  termination: " << termination << " (" << message << ")\n";
  if (!edge_stats.empty()) {
    os << "  residuals          edges   whitened rms      whitened max    above loss scale"
          "   rotation rms (deg)   |log scale| rms\n";
    os << "                             before   after    before   after    before  after"
          "     before   after       before   after\n";
    for (const PoseGraphEdgeStats& s : edge_stats) {
      os << "  " << std::left << std::setw(16) << PoseGraphEdgeTypeName(s.type) << std::right
         << std::setw(7) << s.count << std::fixed << std::setprecision(3) << std::setw(10)
         << s.whitened_rms_before << std::setw(8) << s.whitened_rms_after << std::setw(10)
         << s.whitened_max_before << std::setw(8) << s.whitened_max_after << std::setw(10)
         << s.above_loss_scale_before << std::setw(7) << s.above_loss_scale_after << std::setw(11)
         << s.rotation_deg_rms_before << std::setw(8) << s.rotation_deg_rms_after << std::setw(13)
         << std::setprecision(4) << s.log_scale_rms_before << std::setw(8) << s.log_scale_rms_after
         << "\n";
    }
    os << "  calibration: chi-square per degree of freedom after optimisation";
    for (const PoseGraphEdgeStats& s : edge_stats)
      os << ", " << PoseGraphEdgeTypeName(s.type) << " " << std::setprecision(2) << s.chi2_per_dof_after;
    os << " (calibrated informations give about " << std::setprecision(2) << expected_chi2_per_dof
       << "; more: the edges claim more certainty than they have)\n";
    bool any = false;
    for (const PoseGraphEdgeStats& st : edge_stats) any = any || st.variance_factor > 0;
    if (any) {
      os << "  variance factors (chi-square / redundancy of the inliers, 1 = calibrated)";
      for (const PoseGraphEdgeStats& st : edge_stats)
        if (st.variance_factor > 0)
          os << ", " << PoseGraphEdgeTypeName(st.type) << " " << std::setprecision(3) << st.variance_factor << " ("
             << st.inliers << " edges, redundancy " << std::setprecision(4) << st.redundancy << ")";
      os << "\n";
    }
  }
  return os.str();
}

LocalSolve OptimizePoseGraphLocally(const PoseGraphOptions& options, PoseGraph* graph,
                                    const std::vector<int>& seeds, int max_free_nodes) {
  MAGIST3R_CHECK(graph != nullptr);
  MAGIST3R_REQUIRE(max_free_nodes >= 1, "OptimizePoseGraphLocally: max_free_nodes must be >= 1, got ",
                   max_free_nodes);
  const int n = graph->NumNodes();
  std::vector<std::vector<int>> adjacent(n);
  for (const PoseGraphEdge& e : graph->edges()) {
    adjacent[e.target].push_back(e.source);
    adjacent[e.source].push_back(e.target);
  }
  // Breadth first from the seeds: the window.
  std::vector<int> local(n, -1);  // index in the sub-graph
  std::vector<int> order;
  std::deque<int> queue;
  for (int s : seeds) {
    MAGIST3R_CHECK(s >= 0 && s < n, "OptimizePoseGraphLocally: seed ", s, " out of range");
    if (local[s] >= 0 || static_cast<int>(order.size()) >= max_free_nodes) continue;
    local[s] = static_cast<int>(order.size());
    order.push_back(s);
    queue.push_back(s);
  }
  while (!queue.empty() && static_cast<int>(order.size()) < max_free_nodes) {
    const int v = queue.front();
    queue.pop_front();
    for (int w : adjacent[v]) {
      if (local[w] >= 0) continue;
      if (static_cast<int>(order.size()) >= max_free_nodes) break;
      local[w] = static_cast<int>(order.size());
      order.push_back(w);
      queue.push_back(w);
    }
  }
  LocalSolve out;
  out.free_nodes = static_cast<int>(order.size());
  // The window's other neighbours, held.
  PoseGraph sub;
  for (int v : order) sub.AddNode(graph->node(v));
  std::vector<int> held;
  for (int i = 0; i < out.free_nodes; ++i)
    for (int w : adjacent[order[i]])
      if (local[w] < 0) {
        PoseGraphNode node = graph->node(w);
        node.fixed = true;
        local[w] = sub.AddNode(node);
        held.push_back(w);
      }
  out.held_nodes = static_cast<int>(held.size());
  for (const PoseGraphEdge& e : graph->edges()) {
    const int t = local[e.target], u = local[e.source];
    if (t < 0 || u < 0 || (t >= out.free_nodes && u >= out.free_nodes)) continue;
    PoseGraphEdge copy = e;
    copy.target = t;
    copy.source = u;
    sub.AddEdge(copy);
  }
  out.summary = OptimizePoseGraph(options, &sub);
  for (int i = 0; i < out.free_nodes; ++i) graph->SetWorldFromNode(order[i], sub.WorldFromNode(i));
  return out;
}

}  // namespace magist3r
