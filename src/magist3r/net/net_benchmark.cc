// Agents over gRPC at scale (docs/benchmarks.md, "Agents over the network"):
// one MapService with its SQLite store on loopback and N agent clients in
// threads of this process, each sending copies of a box-room agent's submap
// messages as fast as the server acknowledges them. Measures the bytes per
// submap, the time from Submit to its acknowledgement (mean, p95), the
// acknowledged submaps a second over all agents, the time until the map
// server has served everything, and the refusals the back-pressure made. A
// tool, not a test.
//
//   net_benchmark [--agents 8,16,32] [--frames 80] [--base 4] [--inbox 8]
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "magist3r/map/map_server.h"
#include "magist3r/net/agent_client.h"
#include "magist3r/net/codec.h"
#include "magist3r/net/magist3r.pb.h"
#include "magist3r/net/map_service.h"
#include "magist3r/store/map_store.h"
#include "magist3r/testing/agent_messages.h"
#include "magist3r/util/check.h"
#include "magist3r/util/strings.h"
#include "magist3r/util/timer.h"

using namespace magist3r;

int main(int argc, char** argv) {
  std::vector<int> counts = {8, 16, 32};
  int frames = 80, base = 4, inbox = 8, width = 160;
  for (int i = 1; i + 1 < argc; i += 2) {
    if (!std::strcmp(argv[i], "--agents")) {
      counts.clear();
      for (const std::string& s : Split(argv[i + 1], ',')) counts.push_back(std::stoi(s));
    } else if (!std::strcmp(argv[i], "--frames")) {
      frames = std::stoi(argv[i + 1]);
    } else if (!std::strcmp(argv[i], "--base")) {
      base = std::stoi(argv[i + 1]);
    } else if (!std::strcmp(argv[i], "--width")) {
      width = std::stoi(argv[i + 1]);
    } else if (!std::strcmp(argv[i], "--inbox")) {
      inbox = std::stoi(argv[i + 1]);
    } else {
      std::fprintf(stderr, "usage: net_benchmark [--agents 8,16,32] [--frames 80] [--base 4] [--inbox 8] [--width 160]\n");
      return 2;
    }
  }
  MapServerOptions options;
  options.scheduler.inbox_capacity = inbox;
  const std::vector<std::vector<SubmapMessage>> messages = [&] {
    MapServer probe(options);
    return testing::BoxRoomAgentMessages(base, frames, probe.MessageNeeds(), width);
  }();
  std::printf("%d base agents, %zu submaps each; inbox %d per agent; store synchronous=FULL on %s\n", base,
              messages[0].size(), inbox, std::filesystem::temp_directory_path().c_str());
  {
    // What a message is made of: the keyframe's sparse features (what a
    // keyframe-based system such as COVINS sends: keypoints, ORB descriptors,
    // their 3D points) beside the submap's dense points.
    std::size_t total = 0, quantised = 0, features = 0, points = 0, n = 0;
    for (const auto& list : messages)
      for (const SubmapMessage& m : list) {
        v1::SubmitRequest req, small;
        net::EncodeSubmapMessage(m, &req);
        net::EncodeOptions q;
        q.quantise_points = true;
        net::EncodeSubmapMessage(m, &small, q);
        quantised += small.ByteSizeLong();
        total += req.ByteSizeLong();
        features += req.features().ByteSizeLong() + req.retrieval_descriptor().ByteSizeLong();
        points += static_cast<std::size_t>(req.submap().points_size()) * 4 + req.submap().colors().size() +
                  static_cast<std::size_t>(req.submap().confidence_size()) * 4;
        ++n;
      }
    std::printf("a message (%dx%d): %.0f KB, of which the keyframe's features and descriptor %.0f KB, the dense "
                "points %.0f KB; quantised (--point-precision 16, points and depth): %.0f KB\n",
                width, width * 3 / 4, total / 1e3 / n, features / 1e3 / n, points / 1e3 / n, quantised / 1e3 / n);
  }
  std::printf("%7s %8s %10s %22s %12s %10s %12s %10s %9s\n", "agents", "submaps", "KB/submap", "ack ms mean/p95/max",
              "acked/s", "acked_s", "served_s", "retries", "rss_MiB");
  for (int n : counts) {
    const std::string db = magist3r::StrCat(std::filesystem::temp_directory_path().string(), "/magist3r_net_benchmark_",
                                  getpid(), "_", n, ".db");
    for (const char* ext : {"", "-wal", "-shm"}) std::filesystem::remove(db + ext);
    MapServer server(options);
    MapStore store(db);
    net::MapServiceOptions so;
    for (int a = 0; a < n; ++a) so.agents.push_back(magist3r::StrCat("agent_", a));
    net::MapService service(server, &store, so);
    std::mutex mutex;
    std::vector<double> ack_ms;
    std::atomic<int> retries{0};
    std::atomic<std::int64_t> bytes{0};
    Timer wall;
    std::vector<std::thread> agents;
    for (int a = 0; a < n; ++a)
      agents.emplace_back([&, a] {
        net::AgentClientOptions co;
        co.server = magist3r::StrCat("127.0.0.1:", service.port());
        co.agent = magist3r::StrCat("agent_", a);
        co.retry_seconds = 3600;
        co.deadline_seconds = 600;
        net::AgentClient client(co);
        client.Hello();
        std::vector<double> mine;
        for (SubmapMessage m : messages[a % base]) {
          m.agent = m.submap.agent = co.agent;
          Timer t;
          client.Submit(m);
          mine.push_back(1e3 * t.Seconds());
        }
        client.Finish(AgentRunStats{});
        retries += client.stats().retries;
        bytes += client.stats().bytes_sent;
        std::lock_guard<std::mutex> lock(mutex);
        ack_ms.insert(ack_ms.end(), mine.begin(), mine.end());
      });
    for (auto& t : agents) t.join();
    const double acked_s = wall.Seconds();
    server.Finish();
    const double served_s = wall.Seconds();
    service.Shutdown();
    std::sort(ack_ms.begin(), ack_ms.end());
    double mean = 0;
    for (double v : ack_ms) mean += v;
    mean /= std::max<std::size_t>(1, ack_ms.size());
    const double p95 = ack_ms.empty() ? 0 : ack_ms[std::min(ack_ms.size() - 1, ack_ms.size() * 95 / 100)];
    char ack[64];
    std::snprintf(ack, sizeof(ack), "%.0f / %.0f / %.0f", mean, p95, ack_ms.empty() ? 0.0 : ack_ms.back());
    std::printf("%7d %8zu %10.0f %22s %12.1f %10.1f %12.1f %10d %9.0f\n", n, ack_ms.size(),
                bytes / 1e3 / std::max<std::size_t>(1, ack_ms.size()), ack, ack_ms.size() / acked_s, acked_s, served_s,
                retries.load(), PeakRssBytes() / 1048576.0);
    std::fflush(stdout);
    for (const char* ext : {"", "-wal", "-shm"}) std::filesystem::remove(db + ext);
  }
  return 0;
}
