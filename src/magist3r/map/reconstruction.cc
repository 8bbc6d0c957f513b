#include "magist3r/map/reconstruction.h"

#include <algorithm>
#include <atomic>
#include <cstdio>
#include <filesystem>
#include <map>
#include <mutex>
#include <thread>

#include <nlohmann/json.hpp>

#include "magist3r/geometry/voxel_grid.h"
#include "magist3r/io/ply.h"
#include "magist3r/io/trajectory.h"
#include "magist3r/util/check.h"
#include "magist3r/util/logging.h"
#include "magist3r/util/progress.h"
#include "magist3r/util/timer.h"

namespace magist3r {
namespace fs = std::filesystem;

void RunOptions::Check() const {
  source.Check();
  pipeline.Check();
  if (fusion) server.Check();
  MAGIST3R_REQUIRE(!(fusion && final_ricp_baseline),
                   "the final-RICP baseline replaces fusion: use it with --no-fusion");
  MAGIST3R_REQUIRE(final_ricp_max_points >= 100, "option final_ricp_max_points must be >= 100, got ",
                   final_ricp_max_points);
  MAGIST3R_REQUIRE(map_voxel_fraction > 0 && map_voxel_fraction < 1,
                   "option map_voxel_fraction must be in (0, 1), got ", map_voxel_fraction);
}

int RunResult::TotalFrames() const {
  int n = 0;
  for (const AgentResult& a : agents) n += a.stats.frames_used - a.stats.frames_skipped;
  return n;
}

namespace {

// An agent's whole main segment as one submap (for the final RICP baseline).
Submap WholeMap(const AgentMap& map, double voxel) {
  Submap s;
  s.agent = map.agent();
  s.points = map.SegmentCloud(0, voxel);
  s.metric_scale = map.NumSubmaps() > 0 && map.submap(0).metric_scale;
  s.median_depth = map.NumSubmaps() > 0 ? map.submap(0).median_depth * map.WorldFromSubmap(0).scale : 1.0;
  s.voxel_size = voxel;
  return s;
}

void RunFinalRicpBaseline(const RunOptions& options, std::vector<AgentResult>& agents) {
  if (agents.empty()) return;
  agents[0].in_world = true;
  const AgentMap& world = *agents[0].map;
  const double voxel = MapVoxelSize(world, options.map_voxel_fraction) * 4;
  const Submap target = WholeMap(world, voxel);
  // RICP's feature voxel: the submap default (a fraction of the median
  // depth), grown until the world map has at most final_ricp_max_points there;
  // FPFH RANSAC over a whole apartment at submap resolution takes hours.
  // ICP then refines coarse to fine back down to the submap voxel.
  AlignerOptions aligner = options.pipeline.aligner;
  const double depth = target.median_depth > 0 ? target.median_depth : 1.0;
  double feature_voxel = aligner.ricp_voxel_relative * depth;
  while (VoxelDownsample(target.points, feature_voxel).size() >
         static_cast<std::size_t>(options.final_ricp_max_points))
    feature_voxel *= 1.25;
  aligner.ricp_refine_voxel_relative = aligner.ricp_voxel_relative;  // ICP back down to it
  aligner.ricp_voxel_relative = feature_voxel / depth;
  MAGIST3R_LOG(INFO) << "final RICP baseline: feature voxel " << feature_voxel << " (world map units)";
  auto ricp = CreateSubmapAligner("ricp", aligner);
  for (std::size_t k = 1; k < agents.size(); ++k) {
    AgentMap& map = *agents[k].map;
    const SubmapAlignment a = ricp->Align(target, WholeMap(map, voxel));
    if (!a.success) {
      agents[k].link_failure = a.failure;
      MAGIST3R_LOG(WARNING) << "final RICP baseline: agent " << agents[k].agent
                            << " not linked to the world (" << a.failure << ")";
      continue;
    }
    for (int s = 0; s < map.NumSubmaps(); ++s)
      if (map.Segment(s) == 0) map.SetWorldFromSubmap(s, a.target_from_source * map.WorldFromSubmap(s));
    agents[k].in_world = true;
  }
}

}  // namespace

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
  RunResult result;
  struct Job {
    std::shared_ptr<PointMapSource> source;
    std::unique_ptr<AgentPipeline> pipeline;
  };
  std::vector<Job> jobs(seqs.size());
  for (std::size_t i = 0; i < seqs.size(); ++i) {
    // A thread-safe source (one network in memory) serves every agent.
    if (i > 0 && jobs[0].source->ThreadSafe())
      jobs[i].source = jobs[0].source;
    else
      jobs[i].source = CreatePointMapSource(options.source);
  }
  if (options.fusion) {
    JointPredictor joint;
    if (options.server.merge == "joint") {
      // The server's own source (the shared one when it is thread-safe).
      std::shared_ptr<PointMapSource> source =
          jobs[0].source->ThreadSafe() ? jobs[0].source : CreatePointMapSource(options.source);
      MAGIST3R_REQUIRE(source->SupportsJointWindows(), "--merge joint: source '", source->name(),
                       "' cannot predict a window of several agents' frames (use --merge points "
                       "or ricp, or --source simulated or vggt)");
      std::map<std::string, const AgentSequence*> by_name;
      for (const AgentSequence* s : seqs) by_name[s->name()] = s;
      joint = [source, by_name](const JointWindowRequest& request) {
        std::vector<std::pair<const AgentSequence*, int>> frames;
        for (const JointWindowRequest::Frame& f : request.frames)
          frames.emplace_back(by_name.at(f.agent), f.frame);
        return source->Predict(ReadJointWindow(frames, source->NeedsDepth(), request.window_index));
      };
    }
    result.server = std::make_unique<MapServer>(options.server, nullptr, std::move(joint));
    for (const AgentSequence* s : seqs) result.server->RegisterAgent(s->name());
  }
  std::size_t total_windows = 0;
  AgentPipelineOptions popt = options.pipeline;
  popt.progress = false;  // one bar for all agents below
  for (std::size_t i = 0; i < seqs.size(); ++i) {
    jobs[i].pipeline = std::make_unique<AgentPipeline>(*seqs[i], *jobs[i].source, popt);
    if (result.server) {
      MapServer* server = result.server.get();
      jobs[i].pipeline->SetSubmapCallback(
          [server](const AgentMap& map, int index) { server->Submit(MakeSubmapMessage(map, index)); });
    }
    total_windows += jobs[i].pipeline->NumWindows();
  }
  ProgressBar bar(StrCat("reconstructing ", seqs.size(), " agent", seqs.size() > 1 ? "s" : ""),
                  total_windows, options.pipeline.progress);
  const int threads = std::max(
      1, std::min<int>(static_cast<int>(seqs.size()),
                       options.threads > 0 ? options.threads : static_cast<int>(seqs.size())));
  std::atomic<std::size_t> next{0};
  std::exception_ptr error;
  std::mutex error_mutex;
  auto worker = [&] {
    for (;;) {
      const std::size_t i = next.fetch_add(1);
      if (i >= jobs.size()) return;
      try {
        while (jobs[i].pipeline->Step()) bar.Tick();
        if (result.server) result.server->FinishAgent(seqs[i]->name());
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
  if (result.server) result.server->Finish();

  for (std::size_t i = 0; i < jobs.size(); ++i) {
    AgentResult a;
    a.agent = seqs[i]->name();
    a.stats = jobs[i].pipeline->stats();
    a.map = std::make_unique<AgentMap>(std::move(jobs[i].pipeline->mutable_map()));
    a.in_world = i == 0;
    result.agents.push_back(std::move(a));
  }
  if (options.final_ricp_baseline) RunFinalRicpBaseline(options, result.agents);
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

nlohmann::json ServerJson(const MapServer& server) {
  const MapServerReport& r = server.report();
  // Per agent, the keyframe (sequence frame index) of each submap: what the
  // loops' submap ids refer to (magist3r eval scores the loops with it).
  nlohmann::json keyframes = nlohmann::json::object();
  for (const std::string& agent : server.agents()) {
    const AgentMap& map = server.agent_map(agent);
    nlohmann::json k = nlohmann::json::array();
    for (int s = 0; s < map.NumSubmaps(); ++s) k.push_back(map.submap(s).Keyframe().frame);
    keyframes[agent] = k;
  }
  nlohmann::json loops = nlohmann::json::array();
  for (const LoopRecord& l : r.loops) {
    loops.push_back({{"query", {l.query_agent, l.query_submap}},
                     {"candidate", {l.candidate_agent, l.candidate_submap}},
                     {"score", l.score},
                     {"verified", l.verified},
                     {"accepted", l.accepted},
                     {"linked_components", l.linked_components},
                     {"pending", l.pending},
                     {"free_space_violation", l.free_space_violation},
                     {"inliers", l.inliers},
                     {"failure", l.failure}});
  }
  return {{"submaps", r.submaps},
          {"loop_candidates", r.candidates},
          {"verified", r.verified},
          {"accepted_intra_agent", r.accepted_intra},
          {"accepted_inter_agent", r.accepted_inter},
          {"refused_links", r.refused_links},
          {"joint_windows", r.joint_windows},
          {"joint_seconds", r.joint_seconds},
          {"optimizations", r.optimizations},
          {"detection_seconds", r.detection_seconds},
          {"merge_seconds", r.merge_seconds},
          {"optimization_seconds", r.optimization_seconds},
          {"last_optimization", r.optimizations > 0 ? r.last_optimization.BriefReport() : ""},
          {"components", r.components},
          {"keyframes", keyframes},
          {"loops", loops}};
}

void WriteJson(const std::string& path, const nlohmann::json& j) {
  std::FILE* f = std::fopen(path.c_str(), "w");
  MAGIST3R_REQUIRE(f != nullptr, "cannot write '", path, "'");
  const std::string text = j.dump(2) + "\n";
  const bool ok = std::fwrite(text.data(), 1, text.size(), f) == text.size();
  std::fclose(f);
  MAGIST3R_REQUIRE(ok, "could not write all of '", path, "'");
}

}  // namespace

nlohmann::json WriteRunOutputs(const std::string& out_dir, const RunResult& result,
                               const RunOptions& options, const nlohmann::json& options_json) {
  std::error_code ec;
  fs::create_directories(out_dir, ec);
  MAGIST3R_REQUIRE(!ec && fs::is_directory(out_dir), "cannot create output folder '", out_dir,
                   "' (option --out): ", ec.message());
  auto path = [&](const std::string& name) { return (fs::path(out_dir) / name).string(); };
  MAGIST3R_REQUIRE(!result.agents.empty(), "nothing to write: the run has no agents");
  const double voxel = MapVoxelSize(*result.agents[0].map, options.map_voxel_fraction);
  nlohmann::json agents = nlohmann::json::object();
  PointCloud world;
  for (const AgentResult& a : result.agents) {
    nlohmann::json files = nlohmann::json::array();
    bool in_world = false;
    if (result.server) {
      const MapServer& server = *result.server;
      const AgentMap& map = server.agent_map(a.agent);
      for (std::size_t c = 0; c < server.report().components.size(); ++c) {
        const std::vector<int> submaps = server.SubmapsIn(a.agent, static_cast<int>(c));
        if (submaps.empty()) continue;
        const std::string name = c == 0 ? a.agent + ".tum" : StrCat(a.agent, ".component", c, ".tum");
        WriteTumTrajectory(path(name), map.TrajectoryOf(submaps));
        files.push_back(name);
      }
      in_world = server.InWorld(a.agent);
    } else {
      const AgentMap& map = *a.map;
      for (int seg = 0; seg < map.NumSegments(); ++seg) {
        const std::string name = seg == 0 ? a.agent + ".tum" : StrCat(a.agent, ".segment", seg, ".tum");
        WriteTumTrajectory(path(name), map.SegmentTrajectory(seg));
        files.push_back(name);
      }
      PointCloud cloud = map.SegmentCloud(0, voxel);
      WritePly(path(a.agent + ".ply"), cloud);
      files.push_back(a.agent + ".ply");
      in_world = a.in_world;
      if (in_world) world.Append(cloud);
    }
    nlohmann::json j = StatsJson(a.stats);
    j["files"] = files;
    j["in_world"] = in_world;
    if (!a.link_failure.empty()) j["link_failure"] = a.link_failure;
    agents[a.agent] = j;
  }
  if (result.server) world = result.server->WorldCloud(voxel);
  else if (!world.empty()) world = VoxelDownsample(world, voxel);
  WritePly(path("global.ply"), world);
  if (result.agents.size() == 1) WritePly(path("map.ply"), world);
  const int frames = result.TotalFrames();
  nlohmann::json run = {{"options", options_json},
                        {"agents", agents},
                        {"seconds", result.seconds},
                        {"frames", frames},
                        {"frames_per_second", result.seconds > 0 ? frames / result.seconds : 0.0},
                        {"peak_rss_bytes", result.peak_rss_bytes}};
  if (result.server) run["server"] = ServerJson(*result.server);
  WriteJson(path("run.json"), run);
  return run;
}

std::string RunSummary(const RunResult& result) {
  std::string s;
  char buf[256];
  for (const AgentResult& a : result.agents) {
    const AgentRunStats& st = a.stats;
    const int frames = st.frames_used - st.frames_skipped;
    const bool in_world = result.server ? result.server->InWorld(a.agent) : a.in_world;
    std::snprintf(buf, sizeof(buf),
                  "  %-12s %5d frames  %4d submaps  %d failed merge%s  %d skipped frame%s  %.1f frames/s%s\n",
                  a.agent.c_str(), frames, st.submaps, st.failed_merges,
                  st.failed_merges == 1 ? "" : "s", st.frames_skipped,
                  st.frames_skipped == 1 ? "" : "s", st.seconds > 0 ? frames / st.seconds : 0.0,
                  in_world ? "" : "  (not linked to the world frame)");
    s += buf;
  }
  if (result.server) s += result.server->report().Summary();
  std::snprintf(buf, sizeof(buf), "  total        %5d frames in %.1f s (%.1f frames/s), peak memory %.0f MiB\n",
                result.TotalFrames(), result.seconds,
                result.seconds > 0 ? result.TotalFrames() / result.seconds : 0.0,
                result.peak_rss_bytes / 1048576.0);
  s += buf;
  return s;
}

}  // namespace magist3r
