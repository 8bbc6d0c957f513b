#include "magist3r/testing/synthetic_pose_graph.h"

#include <cmath>
#include <random>

#include "magist3r/geometry/lie.h"
#include "magist3r/util/check.h"

namespace magist3r {
namespace {

constexpr double kDegToRad = M_PI / 180.0;

// Normal and uniform draws from raw 64-bit words (std::*_distribution may
// differ between standard libraries; the same seed gives the same graph).
class Random {
 public:
  explicit Random(std::uint64_t seed) : engine_(seed * 0x9e3779b97f4a7c15ULL + 1) {}
  double Uniform() { return static_cast<double>(engine_() >> 11) * 0x1.0p-53; }
  double Normal() {
    const double u1 = 1.0 - Uniform(), u2 = Uniform();
    return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * M_PI * u2);
  }
  int Int(int lo, int hi) { return lo + static_cast<int>(Uniform() * (hi - lo + 1)); }

 private:
  std::mt19937_64 engine_;
};

}  // namespace

void SyntheticPoseGraphOptions::Check() const {
  const auto nonneg = [](double v) { return std::isfinite(v) && v >= 0; };
  MAGIST3R_REQUIRE(num_nodes >= 2, "SyntheticPoseGraphOptions.num_nodes must be >= 2, got ",
                   num_nodes);
  MAGIST3R_REQUIRE(nodes_per_lap >= 3, "SyntheticPoseGraphOptions.nodes_per_lap must be >= 3, got ",
                   nodes_per_lap);
  MAGIST3R_REQUIRE(std::isfinite(radius) && radius > 0,
                   "SyntheticPoseGraphOptions.radius must be > 0, got ", radius);
  MAGIST3R_REQUIRE(loop_every >= 1, "SyntheticPoseGraphOptions.loop_every must be >= 1, got ",
                   loop_every);
  MAGIST3R_REQUIRE(nonneg(translation_noise),
                   "SyntheticPoseGraphOptions.translation_noise must be >= 0");
  MAGIST3R_REQUIRE(nonneg(rotation_noise_deg),
                   "SyntheticPoseGraphOptions.rotation_noise_deg must be >= 0");
  MAGIST3R_REQUIRE(nonneg(log_scale_noise),
                   "SyntheticPoseGraphOptions.log_scale_noise must be >= 0");
  MAGIST3R_REQUIRE(nonneg(scale_spread), "SyntheticPoseGraphOptions.scale_spread must be >= 0");
  MAGIST3R_REQUIRE(std::isfinite(drift_yaw_deg),
                   "SyntheticPoseGraphOptions.drift_yaw_deg must be finite");
  MAGIST3R_REQUIRE(std::isfinite(drift_log_scale),
                   "SyntheticPoseGraphOptions.drift_log_scale must be finite");
  MAGIST3R_REQUIRE(num_outlier_loops >= 0,
                   "SyntheticPoseGraphOptions.num_outlier_loops must be >= 0, got ",
                   num_outlier_loops);
  MAGIST3R_REQUIRE(num_outlier_loops == 0 || num_nodes > nodes_per_lap / 2 + 1,
                   "SyntheticPoseGraphOptions.num_outlier_loops needs num_nodes > "
                   "nodes_per_lap / 2 + 1");
}

SyntheticPoseGraph MakeSyntheticPoseGraph(const SyntheticPoseGraphOptions& o) {
  o.Check();
  Random rng(o.seed);
  SyntheticPoseGraph out;
  const int n = o.num_nodes;

  // Truth: laps around a ring, the camera looking along the tangent with a
  // small random tilt, each lap a little higher and wider.
  out.world_from_node_truth.resize(n);
  for (int i = 0; i < n; ++i) {
    const int lap = i / o.nodes_per_lap;
    const double theta = 2.0 * M_PI * (i % o.nodes_per_lap) / o.nodes_per_lap;
    const double r = o.radius * (1.0 + 0.02 * std::sin(1.3 * lap));
    const Eigen::Vector3d position(r * std::cos(theta), r * std::sin(theta),
                                   0.1 * lap + 0.05 * o.radius * std::sin(3.0 * theta));
    const Eigen::Vector3d tilt(0.05 * rng.Normal(), 0.05 * rng.Normal(), 0.0);
    const Eigen::Quaterniond rotation =
        Eigen::Quaterniond(Eigen::AngleAxisd(theta + M_PI / 2, Eigen::Vector3d::UnitZ())) *
        SO3Exp(tilt);
    const double scale = o.metric ? 1.0 : std::exp(o.scale_spread * rng.Normal());
    out.world_from_node_truth[i] = Sim3d(scale, rotation, position);
  }

  const double st = o.translation_noise, sr = o.rotation_noise_deg * kDegToRad;
  const double ss = o.metric ? 0.0 : o.log_scale_noise;
  // Information of the noise; a component without noise gets a large one.
  Matrix7d information = Matrix7d::Zero();
  const auto inv_var = [](double s) { return 1.0 / std::max(s * s, 1e-8); };
  for (int k = 0; k < 3; ++k) information(k, k) = inv_var(st);
  for (int k = 3; k < 6; ++k) information(k, k) = inv_var(sr);
  information(6, 6) = inv_var(ss);
  const auto measure = [&](int target, int source) {
    Vector7d noise;
    for (int k = 0; k < 3; ++k) noise(k) = st * rng.Normal();
    for (int k = 3; k < 6; ++k) noise(k) = sr * rng.Normal();
    noise(6) = ss * rng.Normal();
    const Sim3d& a = out.world_from_node_truth[target];
    const Sim3d& b = out.world_from_node_truth[source];
    return a.Inverse() * b * Sim3Exp(noise);
  };

  // Chain edges and the dead-reckoning guess with drift.
  std::vector<Sim3d> guess(n);
  guess[0] = out.world_from_node_truth[0];
  std::vector<PoseGraphEdge> edges;
  Vector7d drift = Vector7d::Zero();
  drift(5) = o.drift_yaw_deg * kDegToRad;
  drift(6) = o.metric ? 0.0 : o.drift_log_scale;
  for (int i = 1; i < n; ++i) {
    PoseGraphEdge e;
    e.target = i - 1;
    e.source = i;
    e.target_from_source = measure(i - 1, i);
    e.information = information;
    e.type = PoseGraphEdgeType::kIntraAgentMerge;
    edges.push_back(e);
    guess[i] = guess[i - 1] * e.target_from_source * Sim3Exp(drift);
  }
  // Loop edges to the previous lap.
  for (int i = o.nodes_per_lap; i < n; i += o.loop_every) {
    PoseGraphEdge e;
    e.target = i - o.nodes_per_lap;
    e.source = i;
    e.target_from_source = measure(e.target, e.source);
    e.information = information;
    e.type = PoseGraphEdgeType::kIntraAgentLoop;
    edges.push_back(e);
  }

  for (int i = 0; i < n; ++i) out.graph.AddNode(guess[i], /*fixed=*/i == 0, o.metric);
  for (const PoseGraphEdge& e : edges) out.graph.AddEdge(e);

  // Outliers: distant pairs measured with a large error.
  const int min_gap = o.nodes_per_lap / 4 + 1;
  for (int k = 0; k < o.num_outlier_loops; ++k) {
    PoseGraphEdge e;
    do {
      e.target = rng.Int(0, n - 1);
      e.source = rng.Int(0, n - 1);
    } while (std::abs(e.target - e.source) < min_gap);
    Vector7d wrong;
    for (int c = 0; c < 3; ++c) wrong(c) = 0.5 * o.radius * rng.Normal();
    for (int c = 3; c < 6; ++c) wrong(c) = 0.8 * rng.Normal();
    wrong(6) = o.metric ? 0.0 : 0.5 * rng.Normal();
    e.target_from_source = measure(e.target, e.source) * Sim3Exp(wrong);
    e.information = information;
    e.type = PoseGraphEdgeType::kIntraAgentLoop;
    out.outlier_edges.push_back(out.graph.AddEdge(e));
  }
  return out;
}

double NodePositionRmse(const PoseGraph& graph, const std::vector<Sim3d>& truth) {
  MAGIST3R_CHECK(static_cast<int>(truth.size()) == graph.NumNodes());
  double sum = 0;
  for (int i = 0; i < graph.NumNodes(); ++i) {
    sum += (graph.WorldFromNode(i).translation - truth[i].translation).squaredNorm();
  }
  return std::sqrt(sum / std::max(1, graph.NumNodes()));
}

}  // namespace magist3r
