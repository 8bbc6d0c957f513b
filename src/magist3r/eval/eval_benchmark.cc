// Timings of the geometry and evaluation kernels (docs/benchmarks.md,
// "Geometry and evaluation"). A tool, not a test:
//   build/src/magist3r/eval/eval_benchmark [num_cloud_points (default 1000000)] [threads (0: all)]
#include <cstdio>
#include <cstdlib>
#include <random>
#include <vector>

#include "magist3r/eval/reconstruction_eval.h"
#include "magist3r/eval/trajectory_eval.h"
#include "magist3r/geometry/lie.h"
#include "magist3r/geometry/ransac.h"
#include "magist3r/geometry/umeyama.h"
#include "magist3r/util/timer.h"

using namespace magist3r;

namespace {

template <typename Fn>
double MicrosPerCall(int calls, Fn fn) {
  Timer t;
  for (int i = 0; i < calls; ++i) fn(i);
  return t.Seconds() * 1e6 / calls;
}

volatile double g_sink = 0;

}  // namespace

int main(int argc, char** argv) {
  const std::size_t n_cloud = argc > 1 ? std::strtoull(argv[1], nullptr, 10) : 1000000;
  const int threads = argc > 2 ? std::atoi(argv[2]) : 0;
  std::mt19937 rng(1);
  std::normal_distribution<double> g(0, 1);
  std::uniform_real_distribution<double> u(-2, 2);

  std::vector<Vector7d> xs(1000);
  for (auto& x : xs) x << g(rng), g(rng), g(rng), 0.5 * g(rng), 0.5 * g(rng), 0.5 * g(rng), 0.3 * g(rng);
  std::printf("Sim3Exp                 %8.3f us\n",
              MicrosPerCall(200000, [&](int i) { g_sink = g_sink + Sim3Exp(xs[i % 1000]).scale; }));
  std::printf("Sim3Log                 %8.3f us\n", MicrosPerCall(200000, [&](int i) {
                const Sim3d T = Sim3Exp(xs[i % 1000]);
                g_sink = g_sink + Sim3Log(T)(0);
              }));
  std::printf("Sim3RightJacobian       %8.3f us\n", MicrosPerCall(20000, [&](int i) {
                g_sink = g_sink + Sim3RightJacobian(xs[i % 1000])(0, 0);
              }));
  std::printf("Sim3RelativeError+Jac   %8.3f us\n", MicrosPerCall(20000, [&](int i) {
                const Sim3d a = Sim3Exp(xs[i % 1000]), b = Sim3Exp(xs[(i + 1) % 1000]);
                g_sink = g_sink + Sim3RelativeError(a, b, a.Inverse() * b).d_a(0, 0);
              }));

  const Sim3d truth(1.7, SO3Exp(Eigen::Vector3d(0.3, -0.2, 0.9)), Eigen::Vector3d(1, 2, 3));
  std::vector<Eigen::Vector3d> src(10000), dst(10000);
  for (std::size_t i = 0; i < src.size(); ++i) {
    src[i] = Eigen::Vector3d(u(rng), u(rng), u(rng));
    dst[i] = truth * src[i] + 0.01 * Eigen::Vector3d(g(rng), g(rng), g(rng));
    if (i % 2) dst[i] = Eigen::Vector3d(u(rng), u(rng), u(rng)) * 3;  // 50% outliers
  }
  std::printf("EstimateSim3 (10k pts)  %8.1f us\n", MicrosPerCall(200, [&](int) {
                g_sink = g_sink + EstimateSim3(src, dst).dst_from_src.scale;
              }));
  RobustAlignmentOptions robust;
  robust.huber_threshold = 0.05;
  {
    Timer t;
    const auto r = EstimateSim3Robust(src, dst, robust);
    std::printf("EstimateSim3Robust (10k pts, 50%% outliers): %.1f ms, %d rounds, scale %.4f (true 1.7)\n",
                t.Seconds() * 1e3, r.iterations, r.dst_from_src.scale);
  }
  {
    const std::vector<Eigen::Vector3d> s1(src.begin(), src.begin() + 1000),
        d1(dst.begin(), dst.begin() + 1000);
    RansacOptions opt;
    opt.max_error = 0.05;
    Timer t;
    const auto r = EstimateSim3Ransac(s1, d1, opt);
    std::printf("EstimateSim3Ransac (1k pts, 50%% outliers): %.2f ms, %d iterations, %d inliers, scale %.4f\n",
                t.Seconds() * 1e3, r.num_iterations, r.num_inliers, r.model.scale);
  }

  // ATE of 4 agents x 2000 poses.
  std::vector<AssociatedTrajectory> trajs(4);
  for (int a = 0; a < 4; ++a) {
    trajs[a].agent = "agent_" + std::to_string(a);
    for (int i = 0; i < 2000; ++i) {
      const Rigid3d gt(SO3Exp(Eigen::Vector3d(0, 0.01 * i, 0)),
                       Eigen::Vector3d(std::sin(0.01 * i + a), 0.1 * std::cos(0.03 * i), 0.002 * i));
      trajs[a].timestamps.push_back(i);
      trajs[a].gt.push_back(gt);
      Rigid3d est = truth.Inverse().TransformPose(gt);
      est.translation += 0.01 * Eigen::Vector3d(g(rng), g(rng), g(rng));
      trajs[a].est.push_back(est);
    }
  }
  {
    Timer t;
    const TrajectoryMetrics m = EvaluateTrajectories(trajs, TrajectoryEvalOptions());
    std::printf("EvaluateTrajectories (4 x 2000 poses): %.2f ms, joint ATE %.3f cm\n",
                t.Seconds() * 1e3, 100 * m.ate_joint.rmse);
  }

  std::vector<Eigen::Vector3f> gt(n_cloud), est(n_cloud);
  std::uniform_real_distribution<float> uf(0, 5);
  std::normal_distribution<float> gf(0, 0.01f);
  for (std::size_t i = 0; i < n_cloud; ++i) {
    gt[i] = Eigen::Vector3f(uf(rng), uf(rng), 0.2f * uf(rng));
    est[i] = gt[i] + Eigen::Vector3f(gf(rng), gf(rng), gf(rng));
  }
  ReconstructionOptions ropt;
  ropt.num_threads = threads;
  Timer t;
  const ReconstructionMetrics m = EvaluateReconstruction(est, gt, ropt);
  std::printf("EvaluateReconstruction (%zu vs %zu points, threads %d): %.2f s, accuracy %.3f cm, "
              "F-score %.3f\n",
              n_cloud, n_cloud, threads, t.Seconds(), 100 * m.accuracy, m.fscore);
  return g_sink == 12345.678 ? 1 : 0;
}
