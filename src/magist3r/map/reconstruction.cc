#include "magist3r/map/reconstruction.h"

#include <algorithm>
#include <atomic>
#include <cstdio>
#include <cerrno>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <set>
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
#include "magist3r/util/strings.h"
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

JointPredictor MakeJointPredictor(std::shared_ptr<PointMapSource> source,
                                  std::function<const AgentSequence*(const std::string&)> sequence_of) {
  return [source, sequence_of](const JointWindowRequest& request) {
    std::vector<std::pair<const AgentSequence*, int>> frames;
    for (const JointWindowRequest::Frame& f : request.frames) {
      const AgentSequence* seq = sequence_of(f.agent);
      MAGIST3R_REQUIRE(seq, "joint window: no frames of agent '", f.agent, "' (its video is not known here)");
      frames.emplace_back(seq, f.frame);
    }
    return source->Predict(ReadJointWindow(frames, source->NeedsDepth(), request.window_index));
  };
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
  // Every agent must give at least one window of two frames, or the run
  // would end with no submaps and look like a success.
  for (const AgentSequence* s : seqs) {
    const int n = s->NumFrames();
    const int stride = options.pipeline.window.frame_stride;
    const int taken = n > 0 ? (n - 1) / stride + 1 : 0;
    MAGIST3R_REQUIRE(taken >= 2, "agent '", s->name(), "' has ", n, " frame", n == 1 ? "" : "s",
                     "; with --stride ", stride, " that leaves ", taken,
                     " frame for its windows, and a window needs at least 2",
                     n >= 2 ? StrCat(" (use --stride at most ", n - 1, ")") : std::string());
  }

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
    if (options.server.merge == MergeStrategy::kJoint) {
      // The server's own source (the shared one when it is thread-safe).
      std::shared_ptr<PointMapSource> source =
          jobs[0].source->ThreadSafe() ? jobs[0].source : CreatePointMapSource(options.source);
      MAGIST3R_REQUIRE(source->SupportsJointWindows(), "--merge joint: source '", source->name(),
                       "' cannot predict a window of several agents' frames (use --merge points "
                       "or ricp, or --source simulated or vggt)");
      std::map<std::string, const AgentSequence*> by_name;
      for (const AgentSequence* s : seqs) by_name[s->name()] = s;
      joint = MakeJointPredictor(source, [by_name](const std::string& agent) {
        const auto it = by_name.find(agent);
        return it == by_name.end() ? nullptr : it->second;
      });
    }
    result.server = std::make_unique<MapServer>(options.server, nullptr, std::move(joint), options.magma);
    for (const AgentSequence* s : seqs) result.server->RegisterAgent(s->name());
    if (options.on_server) options.on_server(*result.server);
  }
  std::size_t total_windows = 0;
  AgentPipelineOptions popt = options.pipeline;
  popt.progress = false;  // one bar for all agents below
  for (std::size_t i = 0; i < seqs.size(); ++i) {
    jobs[i].pipeline = std::make_unique<AgentPipeline>(*seqs[i], *jobs[i].source, popt);
    if (result.server) {
      MapServer* server = result.server.get();
      // The keyframe's features are computed here, in the agent's thread.
      jobs[i].pipeline->SetSubmapCallback([server, needs = server->MessageNeeds(),
                                            observer = options.on_submap](const AgentMap& map, int index) {
        SubmapMessage message = MakeSubmapMessage(map, index, needs);
        if (observer) observer(message);
        server->Submit(std::move(message));
      });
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
  // An agent without a single submap (every window unreadable) is named; a
  // run where no agent has one is an error, not an empty map.
  int with_submaps = 0;
  std::string empty;
  for (AgentResult& a : result.agents) {
    if (a.stats.submaps > 0) {
      ++with_submaps;
      continue;
    }
    const std::string msg = StrCat("agent '", a.agent, "' gave no submap: ", a.stats.frames_skipped, " of ",
                                   a.stats.frames_used, " frames could not be read, ", a.stats.windows,
                                   " windows",
                                   a.stats.warnings.empty() ? std::string() : " (" + a.stats.warnings.front() + ")");
    MAGIST3R_LOG(WARNING) << msg;
    a.stats.warnings.push_back(msg);
    empty += (empty.empty() ? "" : "; ") + msg;
  }
  MAGIST3R_REQUIRE(with_submaps > 0, "the run produced no submap: ", empty);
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
  // And the first and last frame of each submap's window (magist3r eval also
  // scores loops by any views of the two windows).
  nlohmann::json keyframes = nlohmann::json::object(), window_ends = nlohmann::json::object();
  for (const std::string& agent : server.agents()) {
    const AgentMap& map = server.agent_map(agent);
    nlohmann::json k = nlohmann::json::array();
    nlohmann::json w = nlohmann::json::array();
    for (int s = 0; s < map.NumSubmaps(); ++s) {
      const Submap& submap = map.submap(s);
      k.push_back(submap.Keyframe().frame);
      w.push_back({submap.frames.front().frame, submap.frames.back().frame});
    }
    keyframes[agent] = k;
    window_ends[agent] = w;
  }
  // Where each submap's keyframe camera is (world frame for the world
  // component, the component's own frame otherwise) and its component: the
  // viewer draws the loops between them.
  nlohmann::json keyframe_positions = nlohmann::json::object();
  for (const std::string& agent : server.agents()) {
    const AgentMap& map = server.agent_map(agent);
    nlohmann::json k = nlohmann::json::array();
    for (int s = 0; s < map.NumSubmaps(); ++s) {
      const Eigen::Vector3d c = map.WorldFromSubmap(s) * map.submap(s).Keyframe().submap_from_cam.translation;
      k.push_back({c.x(), c.y(), c.z(), server.ComponentOf(agent, s)});
    }
    keyframe_positions[agent] = k;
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
                     {"rejected", l.rejected},
                     {"in_graph", l.in_graph},
                     {"free_space_violation", l.free_space_violation},
                     {"free_space_worst_view", l.free_space_worst_view},
                     {"free_space_self_violation", l.free_space_self_violation},
                     {"inliers", l.inliers},
                     {"views", {l.query_view, l.candidate_view}},
                     {"cloud_verified", l.cloud_verified},
                     {"icp_refined", l.icp_refined},
                     {"icp_correction_deg", l.icp_correction_deg},
                     {"icp_failure", l.icp_failure},
                     {"proposed_by", l.proposed_by},
                     {"merge_fallback", l.merge_fallback},
                     {"failure", l.failure}});
  }
  // Information calibration of the last optimisation: chi-square per degree
  // of freedom per edge type, and what calibrated informations would give.
  nlohmann::json calibration = nlohmann::json::object();
  if (r.optimizations > 0) {
    calibration["expected"] = r.last_optimization.expected_chi2_per_dof;
    for (const PoseGraphEdgeStats& st : r.last_optimization.edge_stats) {
      calibration[PoseGraphEdgeTypeName(st.type)] = st.chi2_per_dof_after;
      // chi-square over redundancy of the inlier edges: 1 when calibrated.
      calibration["variance_factor"][PoseGraphEdgeTypeName(st.type)] = st.variance_factor;
      calibration["inliers"][PoseGraphEdgeTypeName(st.type)] = st.inliers;
    }
    if (r.calibration_rounds > 0) {
      for (int t = 0; t < kNumPoseGraphEdgeTypes; ++t)
        calibration["information_divided_by"][PoseGraphEdgeTypeName(static_cast<PoseGraphEdgeType>(t))] =
            r.information_factors[t];
      calibration["calibration_rounds"] = r.calibration_rounds;
    }
  }
  // The logical clock's log: the order the server served the submaps in
  // (replay it with --replay-order) and why each was served then.
  nlohmann::json order = nlohmann::json::array();
  for (const ScheduleEntry& e : r.order) order.push_back({e.agent, e.submap, ServeReasonName(e.reason)});
  // Server time per submap (ms): its distribution, and each optimisation.
  nlohmann::json process_ms = nlohmann::json::object();
  if (!r.process_seconds.empty()) {
    std::vector<double> ms;
    for (double s : r.process_seconds) ms.push_back(1e3 * s);
    std::sort(ms.begin(), ms.end());
    double sum = 0;
    for (double v : ms) sum += v;
    process_ms = {{"mean", sum / ms.size()},
                  {"p50", ms[ms.size() / 2]},
                  {"p95", ms[std::min(ms.size() - 1, ms.size() * 95 / 100)]},
                  {"max", ms.back()}};
  }
  nlohmann::json optimization_log = nlohmann::json::array();
  for (const auto& o : r.optimization_log) optimization_log.push_back({o.nodes, o.edges, o.seconds});
  return {{"submaps", r.submaps},
          {"process_ms", process_ms},
          {"optimization_log", optimization_log},
          {"keyframe_positions", keyframe_positions},
          {"order", order},
          {"blocked_submits", r.blocked_submits},
          {"pose_graph_chi2_per_dof", calibration},
          {"rejected_loops", r.rejected_loops},
          {"link_retries", r.link_retries},
          {"refused_link_retries", r.refused_link_retries},
          {"bytes_received", r.bytes_received},
          {"bytes_per_submap", r.submaps > 0 ? static_cast<double>(r.bytes_received) / r.submaps : 0.0},
          {"max_submap_bytes", r.max_submap_bytes},
          {"loop_candidates", r.candidates},
          {"verified", r.verified},
          {"accepted_intra_agent", r.accepted_intra},
          {"accepted_inter_agent", r.accepted_inter},
          {"refused_links", r.refused_links},
          {"undone_links", r.undone_links},
          {"link_revalidations", r.revalidations},
          {"refuted_links", r.refuted_links},
          {"cloud_verification", {{"tried", r.cloud_tried}, {"verified", r.cloud_verified},
                                  {"seconds", r.cloud_seconds}}},
          {"icp_refinement", {{"tried", r.icp_tried}, {"refined", r.icp_refined}, {"seconds", r.icp_seconds}}},
          {"loop_proposals", {{"tried", r.proposals_tried}, {"verified", r.proposals_verified}}},
          {"joint_windows", r.joint_windows},
          {"joint_seconds", r.joint_seconds},
          {"joint_fallbacks", r.joint_fallbacks},
          {"magma_merges", r.magma_merges},
          {"magma_seconds", r.magma_seconds},
          {"optimizations", r.optimizations},
          {"local_optimizations", r.local_optimizations},
          {"detection_seconds", r.detection_seconds},
          {"merge_seconds", r.merge_seconds},
          {"optimization_seconds", r.optimization_seconds},
          {"last_optimization", r.optimizations > 0 ? r.last_optimization.BriefReport() : ""},
          {"components", r.components},
          {"keyframes", keyframes},
          {"window_ends", window_ends},
          {"loops", loops}};
}

void WriteJson(const std::string& path, const nlohmann::json& j) {
  // Serialised before the file is opened, and text that is not UTF-8 (a path
  // or agent name in another encoding) replaced, so run.json is never left
  // empty by a JSON error.
  const std::string text = j.dump(2, ' ', false, nlohmann::json::error_handler_t::replace) + "\n";
  std::FILE* f = std::fopen(path.c_str(), "w");
  MAGIST3R_REQUIRE(f != nullptr, "cannot write '", path, "'");
  const bool ok = std::fwrite(text.data(), 1, text.size(), f) == text.size();
  std::fclose(f);
  MAGIST3R_REQUIRE(ok, "could not write all of '", path, "'");
}

// The files a run writes that do not depend on its agents.
const char* const kRunFixedFiles[] = {"run.json", "global.ply", "map.ply", "metrics.json", "metrics.md",
                                      "report.html", "global.glb"};

bool IsPlainFileName(const std::string& name) {
  return !name.empty() && name != "." && name != ".." && name.find('/') == std::string::npos;
}

// The files of the run that wrote `dir` (what its run.json lists, the fixed
// names, and <agent>.* of its agents); empty when it has no readable run.json.
std::set<std::string> PreviousRunFiles(const fs::path& dir) {
  std::set<std::string> files;
  std::error_code rec;
  if (!fs::is_regular_file(dir / "run.json", rec)) return files;  // a FIFO would block
  std::ifstream in(dir / "run.json");
  if (!in) return files;
  nlohmann::json j;
  try {
    in >> j;
  } catch (const std::exception&) {
    return files;
  }
  if (!j.is_object() || !j.contains("agents") || !j["agents"].is_object()) return files;
  for (const char* f : kRunFixedFiles) files.insert(f);
  std::vector<std::string> agents;
  for (const auto& [name, agent] : j["agents"].items()) {
    agents.push_back(name);
    if (!agent.is_object() || !agent.contains("files") || !agent["files"].is_array()) continue;
    for (const auto& f : agent["files"])
      if (f.is_string() && IsPlainFileName(f.get<std::string>())) files.insert(f.get<std::string>());
  }
  std::error_code ec;
  for (fs::directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec)) {
    const std::string name = it->path().filename().string();
    for (const std::string& a : agents) {
      if (!StartsWith(name, a + ".")) continue;
      const std::string rest = name.substr(a.size() + 1);
      if (rest == "tum" || rest == "ply" ||
          ((StartsWith(rest, "component") || StartsWith(rest, "segment")) && EndsWith(rest, ".tum")))
        files.insert(name);
    }
  }
  return files;
}

// True when `inner` is `outer` or inside it (after resolving what exists).
bool IsSameOrInside(const fs::path& inner, const fs::path& outer) {
  std::error_code ec;
  const fs::path a = fs::weakly_canonical(fs::absolute(inner, ec), ec);
  const fs::path b = fs::weakly_canonical(fs::absolute(outer, ec), ec);
  if (ec) return false;
  auto ai = a.begin();
  for (auto bi = b.begin(); bi != b.end(); ++bi, ++ai) {
    if (bi->empty()) continue;  // trailing '/'
    if (ai == a.end() || *ai != *bi) return false;
  }
  return true;
}

}  // namespace

std::vector<std::string> PrepareRunOutputFolder(const std::string& out_dir, const std::string& dataset_path,
                                                bool overwrite, bool* created) {
  if (created != nullptr) *created = false;
  MAGIST3R_REQUIRE(!out_dir.empty(), "--out: no output folder given");
  const fs::path out(out_dir);
  if (!dataset_path.empty()) {
    MAGIST3R_REQUIRE(!IsSameOrInside(out, dataset_path), "--out ", out_dir, " is the dataset folder ",
                     dataset_path, " or inside it; a run never writes into its dataset: choose a "
                     "folder outside it");
  }
  std::error_code ec;
  const fs::file_status st = fs::status(out, ec);
  MAGIST3R_REQUIRE(!fs::exists(st) || fs::is_directory(st), "--out ", out_dir,
                   " exists and is not a folder");
  std::vector<std::string> remove;
  if (fs::exists(st)) {
    std::vector<std::string> entries;
    for (fs::directory_iterator it(out, ec), end; !ec && it != end; it.increment(ec))
      entries.push_back(it->path().filename().string());
    MAGIST3R_REQUIRE(!ec, "--out ", out_dir, ": cannot list the folder (", ec.message(), ")");
    std::sort(entries.begin(), entries.end());
    if (!entries.empty()) {
      const std::set<std::string> previous = PreviousRunFiles(out);
      auto list = [](const std::vector<std::string>& v) {
        std::string s;
        for (std::size_t i = 0; i < v.size() && i < 6; ++i) s += (i ? ", " : "") + v[i];
        if (v.size() > 6) s += StrCat(", ... (", v.size(), " in all)");
        return s;
      };
      MAGIST3R_REQUIRE(overwrite, "--out ", out_dir, " is not empty (",
                       previous.empty() ? "it holds " : "it holds a previous run: ", list(entries),
                       "); refusing to overwrite. Choose a new or empty folder, or pass --overwrite "
                       "to replace the previous run's own files (other files are left alone)");
      std::vector<std::string> kept;
      for (const std::string& e : entries) (previous.count(e) ? remove : kept).push_back(e);
      if (!kept.empty()) {
        MAGIST3R_LOG(WARNING) << "--overwrite: " << out_dir << " also holds files that are not the previous "
                              << "run's; they are left as they are: " << list(kept);
      }
    }
  }
  // Created and written now, so that a folder the run cannot write fails
  // before hours of work, not after.
  const bool existed = fs::exists(st);
  fs::create_directories(out, ec);
  if (created != nullptr) *created = !existed && !ec;
  MAGIST3R_REQUIRE(!ec && fs::is_directory(out), "--out ", out_dir, ": cannot create the folder (",
                   ec ? ec.message() : "not a folder", ")");
  const fs::path probe = out / ".magist3r_write_test";
  {
    std::FILE* f = std::fopen(probe.c_str(), "w");
    MAGIST3R_REQUIRE(f != nullptr, "--out ", out_dir, ": cannot write into the folder (",
                     std::strerror(errno), ")");
    std::fclose(f);
  }
  fs::remove(probe, ec);
  return remove;
}

void RemoveRunFiles(const std::string& out_dir, const std::vector<std::string>& files) {
  for (const std::string& name : files) {
    std::error_code ec;
    const fs::path p = fs::path(out_dir) / name;
    if (!fs::is_regular_file(fs::symlink_status(p, ec))) continue;  // only plain files
    fs::remove(p, ec);
    MAGIST3R_REQUIRE(!ec, "--overwrite: cannot remove the previous run's ", p.string(), ": ", ec.message());
  }
}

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
  // global.ply's agent labels index this list (run.json's "agents" object is
  // sorted by name).
  nlohmann::json point_agents = nlohmann::json::array();
  if (result.server)
    for (const std::string& name : result.server->agents()) point_agents.push_back(name);
  for (const AgentResult& a : result.agents) {
    nlohmann::json files = nlohmann::json::array();
    if (!result.server) point_agents.push_back(a.agent);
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
      cloud.SetLabel(static_cast<std::uint16_t>(point_agents.size() - 1));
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
  // An empty map is named by its cause, not later by the empty file.
  if (world.empty()) {
    const SubmapOptions& so = options.pipeline.submap;
    ThrowError("the reconstructed map has no points (global.ply would be empty): every pixel of every "
               "window was dropped",
               so.min_confidence > 0 ? StrCat(" - is --min-conf ", so.min_confidence,
                                              " above every confidence the source gives?")
                                     : std::string(),
               " (confidence filter --min-conf ", so.min_confidence, ", --conf-percentile ",
               so.confidence_percentile, "; or the source gave no finite depth: check the camera "
               "intrinsics of the dataset's camera.json)");
  }
  WritePly(path("global.ply"), world);
  if (result.agents.size() == 1) WritePly(path("map.ply"), world);
  const int frames = result.TotalFrames();
  nlohmann::json run = {{"options", options_json},
                        {"agents", agents},
                        {"point_agents", point_agents},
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
