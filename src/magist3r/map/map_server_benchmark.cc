// The map server at scale (docs/benchmarks.md, "Map server at scale"): N
// agents' submaps through one MapServer, the server's time per submap as its
// database grows, the pose graph's solves, memory. A tool, not a test.
//
// The messages: K base agents walk circles in one analytic box room (the
// simulated source, `mild`), their submap messages made once as agent
// processes make them (features on the agent's side). Agent i sends base
// agent (i mod K)'s messages under its own name, so copies see exactly the
// same places as their originals: every agent can be linked, and the loop
// database holds N times the base agents' keyframes.
//
//   map_server_benchmark [--agents 8,16,32] [--frames 160] [--base 4] [--loop-interval 0]
//                        [--calibration-max-nodes N] [--local-nodes N] [--local-iterations N]
#include <algorithm>
#include <cstdio>
#include <cstring>
#include <string>
#include <vector>

#include "magist3r/map/map_server.h"
#include "magist3r/testing/agent_messages.h"
#include "magist3r/util/check.h"
#include "magist3r/util/strings.h"
#include "magist3r/util/timer.h"

using namespace magist3r;

namespace {

double Mean(const std::vector<double>& v, std::size_t a, std::size_t b) {
  double s = 0;
  int n = 0;
  for (std::size_t i = a; i < std::min(b, v.size()); ++i, ++n) s += v[i];
  return n ? s / n : 0;
}

double Percentile(std::vector<double> v, std::size_t a, std::size_t b, double q) {
  if (a >= v.size()) return 0;
  std::vector<double> part(v.begin() + a, v.begin() + std::min(b, v.size()));
  std::sort(part.begin(), part.end());
  return part[std::min(part.size() - 1, static_cast<std::size_t>(q * part.size()))];
}

}  // namespace

int main(int argc, char** argv) {
  std::vector<int> agent_counts = {8, 16, 32};
  int frames = 160, base = 4, loop_interval = 0, calibration_max_nodes = -1, local_nodes = -1, local_iterations = -1;
  for (int i = 1; i + 1 < argc; i += 2) {
    if (!std::strcmp(argv[i], "--agents")) {
      agent_counts.clear();
      for (const std::string& s : Split(argv[i + 1], ',')) agent_counts.push_back(std::stoi(s));
    } else if (!std::strcmp(argv[i], "--frames")) {
      frames = std::stoi(argv[i + 1]);
    } else if (!std::strcmp(argv[i], "--loop-interval")) {
      loop_interval = std::stoi(argv[i + 1]);
    } else if (!std::strcmp(argv[i], "--calibration-max-nodes")) {
      calibration_max_nodes = std::stoi(argv[i + 1]);
    } else if (!std::strcmp(argv[i], "--local-nodes")) {
      local_nodes = std::stoi(argv[i + 1]);
    } else if (!std::strcmp(argv[i], "--local-iterations")) {
      local_iterations = std::stoi(argv[i + 1]);
    } else if (!std::strcmp(argv[i], "--base")) {
      base = std::stoi(argv[i + 1]);
    } else {
      std::fprintf(stderr, "usage: map_server_benchmark [--agents 8,16,32] [--frames 160] [--base 4] [--loop-interval 0] [--calibration-max-nodes N] [--local-nodes N] [--local-iterations N]\n");
      return 2;
    }
  }
  MapServerOptions options;
  options.loop_optimize_interval = loop_interval;
  if (local_nodes >= 0) options.local_optimization_nodes = local_nodes;
  if (local_iterations >= 1) options.local_optimization_iterations = local_iterations;
  // The final solve's calibration report (one sparse solve per node) is skipped above this many nodes.
  if (calibration_max_nodes >= 0) options.pose_graph.calibration_max_nodes = calibration_max_nodes;
  Timer make;
  const std::vector<std::vector<SubmapMessage>> messages = [&] {
    MapServer probe(options);
    return testing::BoxRoomAgentMessages(base, frames, probe.MessageNeeds());
  }();
  std::printf("%d base agents, %zu submaps each, made in %.1f s\n", base, messages[0].size(), make.Seconds());
  std::printf("%7s %8s %9s %26s %26s %26s %10s %18s %8s %7s %7s %9s %8s\n", "agents", "submaps", "wall_s",
              "ms/submap 0-100 mean/p95", "ms/submap 100-500", "ms/submap 500+", "optims", "last solve n/e/s",
              "opt_s", "det_s", "merge_s", "linked", "rss_MiB");
  for (int n : agent_counts) {
    MapServer server(options);
    for (int a = 0; a < n; ++a) server.RegisterAgent(StrCat("agent_", a));
    Timer wall;
    // Round robin, as agents that keep pace send them.
    std::size_t most = 0;
    for (const auto& m : messages) most = std::max(most, m.size());
    for (std::size_t k = 0; k < most; ++k)
      for (int a = 0; a < n; ++a) {
        const auto& list = messages[a % base];
        if (k >= list.size()) continue;
        SubmapMessage m = list[k];
        m.agent = m.submap.agent = StrCat("agent_", a);
        server.Submit(std::move(m));
      }
    for (int a = 0; a < n; ++a) server.FinishAgent(StrCat("agent_", a));
    server.Finish();
    const MapServerReport& r = server.report();
    const std::vector<double>& t = r.process_seconds;
    std::vector<double> ms;
    for (double s : t) ms.push_back(1e3 * s);
    int linked = 0;
    for (int a = 0; a < n; ++a) linked += server.InWorld(StrCat("agent_", a));
    const auto& last = r.optimization_log.empty() ? MapServerReport::OptimizationRecord{} : r.optimization_log.back();
    char buf[3][64];
    std::snprintf(buf[0], 64, "%.1f / %.1f", Mean(ms, 0, 100), Percentile(ms, 0, 100, 0.95));
    std::snprintf(buf[1], 64, "%.1f / %.1f", Mean(ms, 100, 500), Percentile(ms, 100, 500, 0.95));
    std::snprintf(buf[2], 64, "%.1f / %.1f", Mean(ms, 500, ms.size()), Percentile(ms, 500, ms.size(), 0.95));
    char solve[64];
    std::snprintf(solve, 64, "%d/%d/%.3f", last.nodes, last.edges, last.seconds);
    std::printf("%7d %8d %9.1f %26s %26s %26s %10d %18s %8.1f %7.1f %7.1f %5d/%-3d %8.0f\n", n, r.submaps, wall.Seconds(),
                buf[0], buf[1], buf[2], r.optimizations, solve, r.optimization_seconds, r.detection_seconds,
                r.merge_seconds, linked, n, PeakRssBytes() / 1048576.0);
    std::fflush(stdout);
  }
  return 0;
}
