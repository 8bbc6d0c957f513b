#include "magist3r/map/reconstruction.h"

#include <algorithm>
#include <atomic>
#include <cstdio>
#include <filesystem>
#include <mutex>
#include <thread>

#include <nlohmann/json.hpp>

#include "magist3r/io/ply.h"
#include "magist3r/io/trajectory.h"
#include "magist3r/util/check.h"
#include "magist3r/util/progress.h"
#include "magist3r/util/timer.h"

namespace magist3r {

void RunOptions::Check() const {
  source.Check();
  pipeline.Check();
  MAGIST3R_REQUIRE(map_voxel_fraction > 0 && map_voxel_fraction < 1,
                   "option map_voxel_fraction must be in (0, 1), got ", map_voxel_fraction);
}

int RunResult::TotalFrames() const {
  int n = 0;
  for (const AgentResult& a : agents) n += a.stats.frames_used - a.stats.frames_skipped;
  return n;
}

RunResult ReconstructAgents(const Dataset& dataset, const std::vector<std::string>& agents,
                                       const RunOptions& options) {
  options.Check();
  std::vector<const AgentSequence*> seqs;
  if (agents.size() == 1 && agents[0] == "all") {
    for (const auto& a : dataset.agents) seqs.push_back(a.get());
  } else {
    for (const std::string& name : agents) seqs.push_back(&dataset.Agent(name));
  }
  MAGIST3R_REQUIRE(!seqs.empty(), "no agents to reconstruct (option --agents)");

  Timer timer;
  struct Job {
    std::unique_ptr<PointMapSource> source;
    std::unique_ptr<AgentPipeline> pipeline;
  };
  std::vector<Job> jobs(seqs.size());
  std::size_t total_windows = 0;
  AgentPipelineOptions popt = options.pipeline;
  popt.progress = false;  // one bar for all agents below
  for (std::size_t i = 0; i < seqs.size(); ++i) {
    jobs[i].source = CreatePointMapSource(options.source);
    jobs[i].pipeline = std::make_unique<AgentPipeline>(*seqs[i], *jobs[i].source, popt);
    total_windows += jobs[i].pipeline->NumWindows();
  }
  ProgressBar bar(StrCat("reconstructing ", seqs.size(), " agent", seqs.size() > 1 ? "s" : ""),
                  total_windows, options.pipeline.progress);
  const int threads = std::max(1, std::min<int>(static_cast<int>(seqs.size()),
                                                options.threads > 0 ? options.threads
                                                                    : static_cast<int>(std::thread::hardware_concurrency())));
  std::atomic<std::size_t> next{0};
  std::exception_ptr error;
  std::mutex error_mutex;
  auto worker = [&] {
    for (;;) {
      const std::size_t i = next.fetch_add(1);
      if (i >= jobs.size()) return;
      try {
        while (jobs[i].pipeline->Step()) bar.Tick();
      } catch (...) {
        std::lock_guard<std::mutex> lock(error_mutex);
        if (!error) error = std::current_exception();
        next = jobs.size();
        return;
      }
    }
  };
  std::vector<std::thread> pool;
  for (int t = 1; t < threads; ++t) pool.emplace_back(worker);
  worker();
  for (auto& t : pool) t.join();
  if (error) std::rethrow_exception(error);
  bar.Finish();

  RunResult result;
  for (std::size_t i = 0; i < jobs.size(); ++i) {
    AgentResult a;
    a.agent = seqs[i]->name();
    a.stats = jobs[i].pipeline->stats();
    a.map = std::make_unique<AgentMap>(std::move(jobs[i].pipeline->mutable_map()));
    result.agents.push_back(std::move(a));
  }
  result.seconds = timer.Seconds();
  result.peak_rss_bytes = PeakRssBytes();
  return result;
}

double MapVoxelSize(const AgentMap& map, double map_voxel_fraction) {
  if (map.NumSubmaps() == 0) return 0.01;
  const double depth = map.submap(0).median_depth * map.WorldFromSubmap(0).scale;
  return std::max(1e-6, map_voxel_fraction * (depth > 0 ? depth : 1.0));
}

namespace {

nlohmann::json StatsJson(const AgentRunStats& s) {
  nlohmann::json stages = nlohmann::json::object();
  for (const auto& [name, e] : s.stages.entries()) {
    stages[name] = {{"seconds", e.seconds},
                    {"calls", e.count},
                    {"ms_per_call", e.count > 0 ? 1000.0 * e.seconds / e.count : 0.0}};
  }
  const int frames = s.frames_used - s.frames_skipped;
  return {{"frames_total", s.frames_total},
          {"frames_used", s.frames_used},
          {"frames_skipped", s.frames_skipped},
          {"windows", s.windows},
          {"submaps", s.submaps},
          {"failed_merges", s.failed_merges},
          {"segments", s.segments},
          {"non_finite_pixels", s.non_finite_pixels},
          {"max_submap_bytes", s.max_submap_bytes},
          {"map_bytes", s.map_bytes},
          {"seconds", s.seconds},
          {"frames_per_second", s.seconds > 0 ? frames / s.seconds : 0.0},
          {"stages", stages},
          {"warnings", s.warnings}};
}

}  // namespace

nlohmann::json WriteRunOutputs(const std::string& out_dir, const RunResult& result,
                               const RunOptions& options,
                               const nlohmann::json& options_json) {
  namespace fs = std::filesystem;
  std::error_code ec;
  fs::create_directories(out_dir, ec);
  MAGIST3R_REQUIRE(!ec && fs::is_directory(out_dir), "cannot create output folder '", out_dir,
                   "' (option --out): ", ec.message());
  nlohmann::json agents = nlohmann::json::object();
  PointCloud single;
  for (const AgentResult& a : result.agents) {
    const AgentMap& map = *a.map;
    nlohmann::json files = nlohmann::json::array();
    for (int seg = 0; seg < map.NumSegments(); ++seg) {
      const std::string name = seg == 0 ? a.agent + ".tum" : StrCat(a.agent, ".segment", seg, ".tum");
      WriteTumTrajectory((fs::path(out_dir) / name).string(), map.SegmentTrajectory(seg));
      files.push_back(name);
    }
    PointCloud cloud = map.SegmentCloud(0, MapVoxelSize(map, options.map_voxel_fraction));
    WritePly((fs::path(out_dir) / (a.agent + ".ply")).string(), cloud);
    files.push_back(a.agent + ".ply");
    if (result.agents.size() == 1) single = std::move(cloud);
    nlohmann::json j = StatsJson(a.stats);
    j["files"] = files;
    agents[a.agent] = j;
  }
  if (result.agents.size() == 1) WritePly((fs::path(out_dir) / "map.ply").string(), single);
  const int frames = result.TotalFrames();
  nlohmann::json run = {{"options", options_json},
                        {"agents", agents},
                        {"seconds", result.seconds},
                        {"frames", frames},
                        {"frames_per_second", result.seconds > 0 ? frames / result.seconds : 0.0},
                        {"peak_rss_bytes", result.peak_rss_bytes}};
  const std::string path = (fs::path(out_dir) / "run.json").string();
  std::FILE* f = std::fopen(path.c_str(), "w");
  MAGIST3R_REQUIRE(f != nullptr, "cannot write '", path, "'");
  const std::string text = run.dump(2) + "\n";
  const bool ok = std::fwrite(text.data(), 1, text.size(), f) == text.size();
  std::fclose(f);
  MAGIST3R_REQUIRE(ok, "could not write all of '", path, "'");
  return run;
}

std::string RunSummary(const RunResult& result) {
  std::string s;
  char buf[256];
  for (const AgentResult& a : result.agents) {
    const AgentRunStats& st = a.stats;
    const int frames = st.frames_used - st.frames_skipped;
    std::snprintf(buf, sizeof(buf),
                  "  %-12s %5d frames  %4d submaps  %d segment%s  %d failed merge%s  %d skipped frame%s  %.1f frames/s\n",
                  a.agent.c_str(), frames, st.submaps, st.segments, st.segments == 1 ? "" : "s",
                  st.failed_merges, st.failed_merges == 1 ? "" : "s", st.frames_skipped,
                  st.frames_skipped == 1 ? "" : "s", st.seconds > 0 ? frames / st.seconds : 0.0);
    s += buf;
  }
  std::snprintf(buf, sizeof(buf), "  total        %5d frames in %.1f s (%.1f frames/s), peak memory %.0f MiB\n",
                result.TotalFrames(), result.seconds,
                result.seconds > 0 ? result.TotalFrames() / result.seconds : 0.0,
                result.peak_rss_bytes / 1048576.0);
  s += buf;
  return s;
}

}  // namespace magist3r
