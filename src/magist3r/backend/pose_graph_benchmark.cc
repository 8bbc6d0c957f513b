// Pose-graph solve time against graph size (docs/benchmarks.md, "Pose graph").
//
//   pose_graph_benchmark [--sizes 10,100,1000,10000] [--threads 1]
//                        [--solver sparse_normal_cholesky] [--sparse_library auto]
//                        [--loss huber]
//                        [--drift_yaw_deg 0] [--drift_log_scale 0] [--verbose 0|1]
//
// For each size: a ring trajectory with loops to the previous lap (50 nodes
// per lap, or n / 2 for n < 100, a loop every 5th node), Gaussian noise on
// every measurement (0.02 translation, 0.3 degrees, 0.005 log scale), the
// initial guess by dead reckoning along the chain (its drift is the random
// walk of the noise, plus an optional systematic drift per step), then
// OptimizePoseGraph with the given options. Prints one table row per size:
// wall seconds of the whole call and of Ceres alone, and the process CPU
// seconds of the call (all threads; on a shared machine the wall time
// includes waiting for a core).
#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <iostream>
#include <string>
#include <vector>

#include "magist3r/backend/pose_graph_optimizer.h"
#include "magist3r/testing/synthetic_pose_graph.h"
#include "magist3r/util/check.h"
#include "magist3r/util/timer.h"

using namespace magist3r;

int main(int argc, char** argv) {
  try {
    std::vector<int> sizes = {10, 100, 1000, 10000};
    PoseGraphOptions options;
    double drift_yaw_deg = 0, drift_log_scale = 0;
    for (int i = 1; i < argc; ++i) {
      const std::string arg = argv[i];
      MAGIST3R_REQUIRE(i + 1 < argc, "option ", arg, " needs a value");
      const std::string value = argv[++i];
      if (arg == "--sizes") {
        sizes.clear();
        std::size_t start = 0;
        while (start <= value.size()) {
          const std::size_t comma = value.find(',', start);
          const std::string item = value.substr(start, comma - start);
          MAGIST3R_REQUIRE(!item.empty(), "--sizes: empty item in '", value, "'");
          sizes.push_back(std::stoi(item));
          if (comma == std::string::npos) break;
          start = comma + 1;
        }
      } else if (arg == "--threads") {
        options.num_threads = std::stoi(value);
      } else if (arg == "--solver") {
        options.linear_solver = value;
      } else if (arg == "--sparse_library") {
        options.sparse_library = value;
      } else if (arg == "--loss") {
        options.loss = value;
      } else if (arg == "--drift_yaw_deg") {
        drift_yaw_deg = std::stod(value);
      } else if (arg == "--drift_log_scale") {
        drift_log_scale = std::stod(value);
      } else if (arg == "--verbose") {
        options.verbose = value == "1";
      } else {
        ThrowError("unknown option ", arg,
                   " (known: --sizes, --threads, --solver, --loss, --drift_yaw_deg, "
                   "--drift_log_scale, --sparse_library, --verbose)");
      }
    }
    options.Check();
    std::printf("%8s %8s %6s %10s %10s %10s %12s %12s %10s %10s  %s\n", "nodes", "edges", "iters",
                "solve_s", "ceres_s", "cpu_s", "cost_before", "cost_after", "ate_before",
                "ate_after", "termination");
    for (const int n : sizes) {
      SyntheticPoseGraphOptions so;
      so.num_nodes = n;
      so.nodes_per_lap = std::min(50, std::max(3, n / 2));  // small graphs get a loop too
      so.loop_every = 5;
      so.drift_yaw_deg = drift_yaw_deg;
      so.drift_log_scale = drift_log_scale;
      so.seed = 7;
      SyntheticPoseGraph s = MakeSyntheticPoseGraph(so);
      const double ate_before = NodePositionRmse(s.graph, s.world_from_node_truth);
      const std::clock_t cpu_start = std::clock();
      const PoseGraphSummary summary = OptimizePoseGraph(options, &s.graph);
      const double cpu_seconds = static_cast<double>(std::clock() - cpu_start) / CLOCKS_PER_SEC;
      const double ate_after = NodePositionRmse(s.graph, s.world_from_node_truth);
      std::printf("%8d %8d %6d %10.3f %10.3f %10.3f %12.4g %12.4g %10.4f %10.4f  %s\n", n,
                  summary.num_edges, summary.iterations, summary.seconds, summary.solver_seconds,
                  cpu_seconds, summary.initial_cost, summary.final_cost, ate_before, ate_after,
                  summary.termination.c_str());
      std::fflush(stdout);
    }
    return 0;
  } catch (const std::exception& e) {
    std::cerr << "pose_graph_benchmark: " << e.what() << "\n";
    return 1;
  }
}
