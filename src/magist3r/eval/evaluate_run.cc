#include "magist3r/eval/evaluate_run.h"

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <limits>
#include <set>
#include <tuple>

#include <nlohmann/json.hpp>

#include "magist3r/io/ply.h"
#include "magist3r/util/check.h"
#include "magist3r/util/logging.h"

namespace fs = std::filesystem;

namespace magist3r {

void EvalOptions::Check() const {
  association.Check();
  trajectory.Check();
  MAGIST3R_REQUIRE(gt_cloud_source == "auto" || gt_cloud_source == "depth" ||
                       gt_cloud_source == "ply",
                   "--gt-cloud: unknown source '", gt_cloud_source,
                   "' (expected auto, depth or ply)");
  gt_cloud.Check();
  reconstruction.Check();
  MAGIST3R_REQUIRE(std::isfinite(est_voxel_size) && est_voxel_size >= 0,
                   "--est-voxel must be >= 0, got ", est_voxel_size);
  loops.Check();
}

Trajectory GroundTruthTrajectory(const AgentSequence& agent, AssociationMode mode) {
  Trajectory t;
  for (int f = 0; f < agent.NumFrames(); ++f) {
    const std::optional<Rigid3d> pose = agent.GroundTruthWorldFromCam(f);
    if (!pose) continue;
    t.push_back({mode == AssociationMode::kFrameIndex ? static_cast<double>(f) : agent.Timestamp(f),
                 *pose});
  }
  return t;
}

std::string AgentTrajectoryPath(const std::string& run_dir, const std::string& agent) {
  return (fs::path(run_dir) / (agent + ".tum")).string();
}

std::string FindRunCloud(const std::string& run_dir) {
  std::error_code ec;
  for (const char* name : {"map.ply", "global.ply"}) {
    const fs::path p = fs::path(run_dir) / name;
    if (fs::is_regular_file(p, ec)) return p.string();
  }
  ThrowError(run_dir, ": no reconstructed cloud (expected ",
             (fs::path(run_dir) / "map.ply").string(), " or ",
             (fs::path(run_dir) / "global.ply").string(),
             "; evaluate trajectories only with --no-recon)");
}

namespace {

std::string GtPointsPath(const Dataset& gt) {
  std::error_code ec;
  const fs::path root(gt.root);
  if (!fs::is_directory(root, ec)) return "";
  const fs::path p = root / "gt_points.ply";
  return fs::is_regular_file(p, ec) ? p.string() : "";
}

// `field` of loop record `i`: [agent, submap] with a listed keyframe.
std::pair<std::string, int> LoopEnd(const nlohmann::json& loop, const char* field, std::size_t i,
                                    const std::map<std::string, std::vector<int>>& keyframes,
                                    const std::string& path) {
  const auto it = loop.find(field);
  MAGIST3R_REQUIRE(it != loop.end() && it->is_array() && it->size() == 2 && (*it)[0].is_string() &&
                       (*it)[1].is_number_integer(),
                   path, ": server.loops[", i, "].", field, " must be [agent, submap id], got ",
                   it == loop.end() ? std::string("nothing") : it->dump());
  const std::string agent = (*it)[0].get<std::string>();
  const long long submap = (*it)[1].get<long long>();
  const auto k = keyframes.find(agent);
  MAGIST3R_REQUIRE(k != keyframes.end(), path, ": server.loops[", i, "].", field, " names agent '", agent,
                   "', which server.keyframes does not list");
  MAGIST3R_REQUIRE(submap >= 0 && submap < static_cast<long long>(k->second.size()), path, ": server.loops[", i,
                   "].", field, " names submap ", submap, " of agent '", agent, "', but server.keyframes lists ",
                   k->second.size(), " submaps for it");
  return {agent, static_cast<int>(submap)};
}

// Scores the accepted loops of the run into result.loops and
// result.inter_agent_loops, or says in result.loops_note why not.
void EvaluateRunLoops(const Dataset& gt, const std::string& run_dir, const EvalOptions& options,
                      EvalResult& result) {
  const std::optional<RunLoops> run = ReadRunLoops(run_dir);
  if (!run) {
    result.loops_note = "no map server keyframes in run.json";
    return;
  }
  const std::string path = (fs::path(run_dir) / "run.json").string();
  std::vector<LoopGroundTruthKeyframe> keyframes;
  std::set<std::string> listed;
  bool have_ends = !run->window_ends.empty();
  for (const auto& [name, frames] : run->keyframes) {
    const AgentSequence* agent = nullptr;
    for (const auto& a : gt.agents)
      if (a->name() == name) agent = a.get();
    if (agent == nullptr) {
      MAGIST3R_LOG(WARNING) << path << ": agent '" << name
                            << "' is not in the ground truth; its loops are not scored";
      continue;
    }
    if (!agent->HasGroundTruth()) {
      result.loops_note = StrCat("agent '", name, "' has no ground-truth poses");
      return;
    }
    const PinholeCamera camera = agent->Camera();
    const auto ends = run->window_ends.find(name);
    if (ends == run->window_ends.end() || ends->second.size() != frames.size()) have_ends = false;
    // One frame's ground truth; false (with result.loops_note) when it has none.
    auto ground_truth = [&](int f, const std::string& what, std::size_t s, LoopGroundTruthKeyframe* k) {
      MAGIST3R_REQUIRE(f < agent->NumFrames(), path, ": server.", what, ".", name, "[", s, "] is frame ", f,
                       ", but the ground truth of agent '", name, "' has ", agent->NumFrames(),
                       " frames (a run of another dataset?)");
      const std::optional<Rigid3d> pose = agent->GroundTruthWorldFromCam(f);
      if (!pose) {
        result.loops_note = StrCat("no ground-truth pose for frame ", f, " of agent '", name, "'");
        return false;
      }
      k->agent = name;
      k->submap_id = static_cast<int>(s);
      k->camera = camera;
      k->world_from_cam = *pose;
      if (agent->HasDepth()) {
        try {
          k->depth = agent->ReadDepth(f);
        } catch (const Error& e) {  // unreadable here as in the run: say so, do not stop
          result.loops_note = StrCat("loops not scored: ", e.what());
          MAGIST3R_LOG(WARNING) << result.loops_note;
          return false;
        }
      }
      return true;
    };
    for (std::size_t s = 0; s < frames.size(); ++s) {
      LoopGroundTruthKeyframe k;
      if (!ground_truth(frames[s], "keyframes", s, &k)) return;
      if (have_ends) {
        for (int f : {ends->second[s].first, ends->second[s].second}) {
          if (f == frames[s]) continue;
          LoopGroundTruthKeyframe v;
          if (!ground_truth(f, "window_ends", s, &v)) return;
          k.other_views.push_back(std::move(v));
        }
      }
      keyframes.push_back(std::move(k));
    }
    listed.insert(name);
  }
  std::vector<LoopPair> detected;
  for (const LoopPair& p : run->accepted)
    if (listed.count(p.agent_a) && listed.count(p.agent_b)) detected.push_back(p);
  LoopEvaluationOptions o = options.loops;
  o.inter_agent_only = true;
  if (have_ends) result.inter_agent_window_loops = EvaluateLoops(keyframes, detected, o);
  // The keyframes alone for the other two.
  for (LoopGroundTruthKeyframe& k : keyframes) k.other_views.clear();
  o.inter_agent_only = false;
  result.loops = EvaluateLoops(keyframes, detected, o);
  o.inter_agent_only = true;
  result.inter_agent_loops = EvaluateLoops(keyframes, detected, o);
}

// The JSON object in `path` (RUN_DIR/run.json); nullopt when there is no
// such regular file (a FIFO counts as none: it would block). Throws naming the
// file for invalid JSON or a top level that is not an object.
std::optional<nlohmann::json> ReadRunJson(const std::string& path) {
  std::error_code ec;
  if (!fs::is_regular_file(path, ec)) return std::nullopt;
  std::ifstream in(path, std::ios::binary);
  MAGIST3R_REQUIRE(in.good(), path, ": cannot open for reading");
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(in);
  } catch (const std::exception& e) {
    ThrowError(path, ": not valid JSON (", e.what(), ")");
  }
  MAGIST3R_REQUIRE(j.is_object(), path, ": expected a JSON object at the top level");
  return j;
}

}  // namespace

std::optional<RunLoops> ReadRunLoops(const std::string& run_dir) {
  const std::string path = (fs::path(run_dir) / "run.json").string();
  const std::optional<nlohmann::json> run = ReadRunJson(path);
  if (!run) return std::nullopt;
  const nlohmann::json& j = *run;
  const auto server = j.find("server");
  if (server == j.end() || server->is_null()) return std::nullopt;
  MAGIST3R_REQUIRE(server->is_object(), path, ": 'server' must be an object, got ", server->type_name());
  const auto keyframes = server->find("keyframes");
  if (keyframes == server->end()) return std::nullopt;
  MAGIST3R_REQUIRE(keyframes->is_object(), path,
                   ": server.keyframes must be an object (agent -> keyframe frame per submap), got ",
                   keyframes->type_name());
  RunLoops r;
  for (const auto& [agent, frames] : keyframes->items()) {
    MAGIST3R_REQUIRE(frames.is_array(), path, ": server.keyframes.", agent,
                     " must be an array of frame indices, got ", frames.type_name());
    std::vector<int>& out = r.keyframes[agent];
    for (std::size_t s = 0; s < frames.size(); ++s) {
      MAGIST3R_REQUIRE(frames[s].is_number_integer() && frames[s].get<long long>() >= 0 &&
                           frames[s].get<long long>() <= std::numeric_limits<int>::max(),
                       path, ": server.keyframes.", agent, "[", s, "] must be a frame index (an integer >= 0), got ",
                       frames[s].dump());
      out.push_back(frames[s].get<int>());
    }
  }
  const auto ends = server->find("window_ends");
  if (ends != server->end()) {
    MAGIST3R_REQUIRE(ends->is_object(), path,
                     ": server.window_ends must be an object (agent -> [first, last] frame per submap), got ",
                     ends->type_name());
    for (const auto& [agent, list] : ends->items()) {
      const auto k = r.keyframes.find(agent);
      MAGIST3R_REQUIRE(k != r.keyframes.end() && list.is_array() && list.size() == k->second.size(), path,
                       ": server.window_ends.", agent, " must list one [first, last] per submap of server.keyframes.",
                       agent);
      auto& out = r.window_ends[agent];
      for (std::size_t s = 0; s < list.size(); ++s) {
        const nlohmann::json& e = list[s];
        auto frame = [&](int i) {
          return e[i].is_number_integer() && e[i].get<long long>() >= 0 &&
                 e[i].get<long long>() <= std::numeric_limits<int>::max();
        };
        MAGIST3R_REQUIRE(e.is_array() && e.size() == 2 && frame(0) && frame(1) && e[0].get<int>() <= e[1].get<int>(),
                         path, ": server.window_ends.", agent, "[", s,
                         "] must be [first, last] frame indices (integers, 0 <= first <= last), got ", e.dump());
        out.emplace_back(e[0].get<int>(), e[1].get<int>());
      }
    }
  }
  const auto loops = server->find("loops");
  MAGIST3R_REQUIRE(loops != server->end() && loops->is_array(), path,
                   ": server.loops must be an array of loop records (server.keyframes is there)");
  for (std::size_t i = 0; i < loops->size(); ++i) {
    const nlohmann::json& l = (*loops)[i];
    MAGIST3R_REQUIRE(l.is_object(), path, ": server.loops[", i, "] must be an object, got ", l.type_name());
    const auto accepted = l.find("accepted");
    MAGIST3R_REQUIRE(accepted != l.end() && accepted->is_boolean(), path, ": server.loops[", i,
                     "].accepted must be true or false");
    const auto [qa, qs] = LoopEnd(l, "query", i, r.keyframes, path);
    const auto [ca, cs] = LoopEnd(l, "candidate", i, r.keyframes, path);
    if (accepted->get<bool>()) r.accepted.push_back({qa, qs, ca, cs});
  }
  return r;
}

namespace {

// What run.json says of one agent.
struct RunAgentInfo {
  bool in_world = true;
  int frames_used = -1;  // -1: not recorded
};

// RUN_DIR/run.json's "agents" section; empty without run.json. Throws naming
// the file for invalid JSON or malformed fields.
std::map<std::string, RunAgentInfo> ReadRunAgents(const std::string& run_dir) {
  std::map<std::string, RunAgentInfo> out;
  const std::string path = (fs::path(run_dir) / "run.json").string();
  const std::optional<nlohmann::json> run = ReadRunJson(path);
  if (!run) return out;
  const nlohmann::json& j = *run;
  const auto agents = j.find("agents");
  if (agents == j.end()) return out;
  MAGIST3R_REQUIRE(agents->is_object(), path, ": 'agents' must be an object, got ", agents->type_name());
  for (const auto& [name, a] : agents->items()) {
    MAGIST3R_REQUIRE(a.is_object(), path, ": agents.", name, " must be an object, got ", a.type_name());
    RunAgentInfo info;
    if (const auto w = a.find("in_world"); w != a.end()) {
      MAGIST3R_REQUIRE(w->is_boolean(), path, ": agents.", name, ".in_world must be true or false, got ",
                       w->dump());
      info.in_world = w->get<bool>();
    }
    if (const auto f = a.find("frames_used"); f != a.end()) {
      MAGIST3R_REQUIRE(f->is_number_integer() && f->get<long long>() >= 0 &&
                           f->get<long long>() <= std::numeric_limits<int>::max(),
                       path, ": agents.", name, ".frames_used must be an integer >= 0, got ", f->dump());
      info.frames_used = f->get<int>();
    }
    out[name] = info;
  }
  return out;
}

// The trajectory files of `agent` in the run folder besides <agent>.tum:
// (kind, index, path) for <agent>.componentK.tum and <agent>.segmentK.tum,
// sorted.
struct PartFile {
  std::string kind;  // "component" or "segment"
  int index = 0;
  std::string path;
  bool operator<(const PartFile& o) const {
    return std::tie(kind, index, path) < std::tie(o.kind, o.index, o.path);
  }
};
std::vector<PartFile> AgentPartFiles(const std::string& run_dir, const std::string& agent) {
  std::vector<PartFile> out;
  std::error_code ec;
  for (const auto& entry : fs::directory_iterator(run_dir, ec)) {
    const std::string name = entry.path().filename().string();
    for (const char* kind : {"component", "segment"}) {
      const std::string prefix = agent + "." + kind;
      if (name.size() <= prefix.size() + 4 || name.compare(0, prefix.size(), prefix) != 0 ||
          name.compare(name.size() - 4, 4, ".tum") != 0)
        continue;
      const std::string digits = name.substr(prefix.size(), name.size() - prefix.size() - 4);
      if (digits.empty() || digits.size() > 6 ||
          !std::all_of(digits.begin(), digits.end(), [](char c) { return c >= '0' && c <= '9'; }))
        continue;
      out.push_back({kind, std::stoi(digits), entry.path().string()});
    }
  }
  std::sort(out.begin(), out.end());
  return out;
}

// Reads and associates one trajectory file of an agent against its
// ground-truth trajectory `gt_traj`; nullopt (and the reason in *why) when
// it is missing, unreadable, empty or matches too few poses. The timestamps
// (us) of every pose it reads go into *timestamps.
std::optional<AssociatedTrajectory> TryAssociate(const std::string& agent, const Trajectory& gt_traj,
                                                 const std::string& path, const EvalOptions& options,
                                                 std::string* why, std::set<long long>* timestamps) {
  std::error_code ec;
  if (!fs::exists(path, ec)) {
    *why = StrCat("missing trajectory ", path);
    return std::nullopt;
  }
  try {
    MAGIST3R_REQUIRE(fs::is_regular_file(path, ec), path, ": not a regular file");
    const Trajectory est = ReadTumTrajectory(path);
    for (const TimedPose& tp : est) timestamps->insert(std::llround(tp.timestamp * 1e6));
    return AssociateTrajectories(agent, est, gt_traj, options.association, path);
  } catch (const Error& e) {
    *why = e.what();
    return std::nullopt;
  }
}

// Median distance to the nearest other point over a sample of the cloud.
double CloudSpacing(const std::vector<Eigen::Vector3f>& points) {
  if (points.size() < 2) return 0;
  const PointKdTree tree(points);
  const std::size_t step = std::max<std::size_t>(1, points.size() / 2000);
  std::vector<double> d;
  for (std::size_t i = 0; i < points.size(); i += step) {
    const double dist = tree.NearestOtherDistance(i);
    if (std::isfinite(dist)) d.push_back(dist);
  }
  if (d.empty()) return 0;
  std::nth_element(d.begin(), d.begin() + d.size() / 2, d.end());
  return d[d.size() / 2];
}

}  // namespace

LinkableBound ComputeLinkableBound(const std::string& dataset_root, const std::string& world_agent,
                                   std::vector<AgentCoverage>* coverage, int team_covered_frames) {
  LinkableBound b;
  b.world_agent = world_agent;
  std::error_code ec;
  const fs::path path = fs::path(dataset_root) / "overlap.json";
  if (dataset_root.empty() || !fs::is_regular_file(path, ec)) {
    b.note = "the dataset has no overlap.json (co-visibility of its agents not known)";
    return b;
  }
  nlohmann::json j;
  try {
    std::ifstream in(path, std::ios::binary);
    j = nlohmann::json::parse(in);
  } catch (const std::exception& e) {
    ThrowError(path.string(), ": not valid JSON (", e.what(), ")");
  }
  const nlohmann::json* graph = nullptr;
  if (j.is_object() && j.contains("covisibility") && j["covisibility"].is_object() &&
      j["covisibility"].contains("graph"))
    graph = &j["covisibility"]["graph"];
  if (graph == nullptr) {
    b.note = StrCat(path.string(), " has no covisibility.graph (written before co-visibility was measured)");
    return b;
  }
  const auto linked = graph->find("linked_to_first");
  MAGIST3R_REQUIRE(graph->is_object() && linked != graph->end() && linked->is_array(), path.string(),
                   ": covisibility.graph.linked_to_first must be an array of agent names");
  std::set<std::string> names;
  for (const auto& n : *linked) {
    MAGIST3R_REQUIRE(n.is_string(), path.string(), ": covisibility.graph.linked_to_first must hold agent names, got ",
                     n.dump());
    names.insert(n.get<std::string>());
  }
  MAGIST3R_REQUIRE(names.count(world_agent) > 0, path.string(), ": covisibility.graph.linked_to_first does not name ",
                   "the world agent '", world_agent, "' (an overlap.json of another dataset?)");
  b.known = true;
  b.source = path.string();
  int team_frames = 0;
  for (AgentCoverage& c : *coverage) {
    team_frames += c.evaluated_frames;
    c.linkable = names.count(c.agent) > 0;
    if (!c.linkable) continue;
    b.linkable_agents.push_back(c.agent);
    b.linkable_frames += c.evaluated_frames;
  }
  b.bound = team_frames > 0 ? static_cast<double>(b.linkable_frames) / team_frames : 0;
  b.coverage_of_bound = b.linkable_frames > 0 ? static_cast<double>(team_covered_frames) / b.linkable_frames : 0;
  return b;
}

EvalResult EvaluateRun(const Dataset& gt, const std::string& run_dir, const EvalOptions& options) {
  options.Check();
  std::error_code ec;
  MAGIST3R_REQUIRE(fs::exists(run_dir, ec), "run folder not found: ", run_dir, " (option --est)");
  MAGIST3R_REQUIRE(fs::is_directory(run_dir, ec), run_dir,
                   ": not a folder (option --est takes the run's output folder, which holds "
                   "<agent>.tum and global.ply)");
  EvalResult result;
  result.gt_path = gt.root;
  result.run_dir = run_dir;
  result.options = options;

  std::vector<const AgentSequence*> agents;
  std::string names;
  for (const auto& a : gt.agents) {
    names += (names.empty() ? "" : ", ") + a->name();
    if (!a->HasGroundTruth()) continue;
    if (!options.agents.empty() &&
        std::find(options.agents.begin(), options.agents.end(), a->name()) == options.agents.end())
      continue;
    agents.push_back(a.get());
  }
  for (const std::string& wanted : options.agents) {
    bool found = false;
    for (const auto& a : gt.agents) found = found || (a->name() == wanted && a->HasGroundTruth());
    MAGIST3R_REQUIRE(found, gt.root, ": no ground-truth agent '", wanted,
                     "' to evaluate (option --agents; the dataset has: ", names, ")");
  }
  MAGIST3R_REQUIRE(!agents.empty(), gt.root, ": the dataset has no ground-truth poses (agents: ",
                   names, ")");

  const std::map<std::string, RunAgentInfo> run_agents = ReadRunAgents(run_dir);
  std::vector<AssociatedTrajectory> associated;
  std::set<std::string> expected;
  // Parts outside the world frame, keyed by label.
  std::map<std::string, std::vector<AssociatedTrajectory>> parts;
  std::map<std::string, std::vector<std::string>> part_files;
  for (const AgentSequence* agent : agents) {
    const std::string& name = agent->name();
    const std::string path = AgentTrajectoryPath(run_dir, name);
    expected.insert(fs::path(path).filename().string());
    const auto info = run_agents.find(name);
    const bool in_world = info == run_agents.end() || info->second.in_world;
    AgentCoverage cov;
    cov.agent = name;
    const Trajectory gt_traj = GroundTruthTrajectory(*agent, options.association.mode);
    std::set<long long> seen;  // timestamps (us) of every pose of the agent's files
    std::string why;
    std::optional<AssociatedTrajectory> world = TryAssociate(name, gt_traj, path, options, &why, &seen);
    if (world && in_world) {
      cov.covered_frames = world->size();
      associated.push_back(std::move(*world));
    } else if (world) {
      cov.note = "never linked to the world frame";
      parts[name + " (own frame)"].push_back(std::move(*world));
      part_files[name + " (own frame)"].push_back(path);
    } else {
      cov.note = why;
    }
    for (const PartFile& f : AgentPartFiles(run_dir, name)) {
      expected.insert(fs::path(f.path).filename().string());
      const std::string label =
          f.kind == "component" ? StrCat("component ", f.index) : StrCat(name, " segment ", f.index);
      std::string part_why;
      std::optional<AssociatedTrajectory> t = TryAssociate(name, gt_traj, f.path, options, &part_why, &seen);
      if (!t) {
        MAGIST3R_LOG(WARNING) << part_why << "; this part is not scored";
        continue;
      }
      parts[label].push_back(std::move(*t));
      part_files[label].push_back(f.path);
    }
    if (info != run_agents.end() && info->second.frames_used >= 0) {
      cov.evaluated_frames = info->second.frames_used;
      cov.frames_origin = "run.json frames_used";
    } else if (!seen.empty()) {
      cov.evaluated_frames = static_cast<int>(seen.size());
      cov.frames_origin = "the agent's trajectory files";
    } else {
      cov.evaluated_frames = static_cast<int>(gt_traj.size());
      cov.frames_origin = "ground-truth frames";
    }
    cov.covered_frames = std::min(cov.covered_frames, cov.evaluated_frames);
    cov.coverage = cov.evaluated_frames > 0 ? static_cast<double>(cov.covered_frames) / cov.evaluated_frames : 0;
    if (!cov.note.empty()) {
      MAGIST3R_LOG(WARNING) << "agent '" << name << "' is not in the world frame (" << cov.note
                            << "): coverage 0 of its " << cov.evaluated_frames << " frames";
    }
    result.team_evaluated_frames += cov.evaluated_frames;
    result.team_covered_frames += cov.covered_frames;
    result.coverage.push_back(std::move(cov));
  }
  result.team_coverage = result.team_evaluated_frames > 0
                             ? static_cast<double>(result.team_covered_frames) / result.team_evaluated_frames
                             : 0;
  result.linkable = ComputeLinkableBound(gt.root, gt.agents.front()->name(), &result.coverage,
                                         result.team_covered_frames);
  for (const auto& entry : fs::directory_iterator(run_dir, ec)) {
    const std::string name = entry.path().filename().string();
    if (entry.path().extension() == ".tum" && !expected.count(name)) {
      MAGIST3R_LOG(WARNING) << entry.path().string()
                            << ": no scored ground-truth agent of this name; not evaluated";
    }
  }

  for (auto& [label, trajs] : parts) {
    PartMetrics pm;
    pm.label = label;
    pm.files = part_files[label];
    std::vector<double> errors;
    try {
      pm.gt_from_est = AlignTrajectories(trajs, options.trajectory.alignment);
    } catch (const Error& e) {
      MAGIST3R_LOG(WARNING) << label << ": " << e.what() << "; this part is not scored";
      continue;
    }
    for (const AssociatedTrajectory& t : trajs) {
      pm.agents.push_back(t.agent);
      pm.num_poses += t.size();
      const std::vector<double> e = AbsolutePositionErrors(t, pm.gt_from_est);
      errors.insert(errors.end(), e.begin(), e.end());
    }
    pm.ate = ComputeStats(errors);
    result.parts.push_back(std::move(pm));
  }

  if (associated.empty()) {
    MAGIST3R_LOG(WARNING) << run_dir << ": no agent is in the world frame; no joint ATE and no "
                          << "reconstruction metrics";
  } else {
    result.has_world_trajectories = true;
    result.trajectory = EvaluateTrajectories(associated, options.trajectory);
    for (std::size_t k = 0; k < associated.size(); ++k) {
      const AssociatedTrajectory& t = associated[k];
      AgentPlotData p;
      p.agent = t.agent;
      p.timestamps = t.timestamps;
      for (int i = 0; i < t.size(); ++i) {
        p.gt_positions.push_back(t.gt[i].translation);
        p.est_positions.push_back(result.trajectory.joint_gt_from_est * t.est[i].translation);
      }
      p.errors = result.trajectory.agents[k].errors_joint;
      result.plots.push_back(std::move(p));
    }
  }

  if (options.evaluate_loops) EvaluateRunLoops(gt, run_dir, options, result);

  if (!options.evaluate_reconstruction || !result.has_world_trajectories) return result;
  result.est_cloud_path = FindRunCloud(run_dir);
  const PointCloud est_cloud = ReadPly(result.est_cloud_path);
  MAGIST3R_REQUIRE(!est_cloud.empty(), result.est_cloud_path, ": the point cloud is empty");
  std::vector<Eigen::Vector3f> est_points =
      TransformPoints(result.trajectory.joint_gt_from_est, est_cloud.points);
  if (options.est_voxel_size > 0) {
    VoxelCentroids v(options.est_voxel_size);
    for (const auto& p : est_points) v.Add(p.cast<double>());
    est_points = v.Centroids();
  }

  // One ground-truth cloud for the dataset, whichever agents are scored.
  std::vector<Eigen::Vector3f> gt_points;
  const std::string ply = GtPointsPath(gt);
  if (options.gt_cloud_source == "ply" || (options.gt_cloud_source == "auto" && !ply.empty())) {
    MAGIST3R_REQUIRE(!ply.empty(), gt.root,
                     ": --gt-cloud ply needs a gt_points.ply in the dataset folder");
    gt_points = ReadPly(ply).points;
    MAGIST3R_REQUIRE(!gt_points.empty(), ply, ": the point cloud is empty");
    result.gt_cloud_origin = ply;
  } else {
    GroundTruthCloudOptions cloud_options = options.gt_cloud;
    cloud_options.agents.clear();
    gt_points = BuildGroundTruthCloud(gt, cloud_options);
    result.gt_cloud_origin =
        StrCat("depth of every agent (every ", options.gt_cloud.frame_stride, " frames, every ",
               options.gt_cloud.pixel_stride, " pixels, ", options.gt_cloud.voxel_size, " m voxels)");
  }
  result.gt_cloud_spacing = CloudSpacing(gt_points);
  if (result.gt_cloud_spacing > 0.5 * options.reconstruction.fscore_threshold) {
    result.gt_cloud_note = StrCat("the ground-truth points are ", result.gt_cloud_spacing * 100,
                                  " cm apart (median), not well below the F-score threshold of ",
                                  options.reconstruction.fscore_threshold * 100,
                                  " cm: precision, recall and F-score are quantised by the ground truth");
    MAGIST3R_LOG(WARNING) << result.gt_cloud_origin << ": " << result.gt_cloud_note;
  }
  result.reconstruction = EvaluateReconstruction(est_points, gt_points, options.reconstruction);
  return result;
}

std::string CoverageSummaryLine(const EvalResult& r) {
  int in_world = 0;
  std::string apart;
  for (const AgentCoverage& c : r.coverage) {
    if (c.note.empty()) ++in_world;
    else apart += StrCat(apart.empty() ? "" : ", ", c.agent);
  }
  char buf[128];
  if (r.has_world_trajectories)
    std::snprintf(buf, sizeof(buf), "joint ATE %.2f cm", r.trajectory.ate_joint.rmse * 100);
  else
    std::snprintf(buf, sizeof(buf), "joint ATE n/a");
  char cov[160];
  std::snprintf(cov, sizeof(cov), " over %d of %zu agents, coverage %.1f %% (%d/%d frames)", in_world,
                r.coverage.size(), 100 * r.team_coverage, r.team_covered_frames, r.team_evaluated_frames);
  std::string s = std::string(buf) + cov;
  if (r.linkable.known) {
    char bound[160];
    std::snprintf(bound, sizeof(bound), ", linkable bound %.1f %% (%zu of %zu agents co-visible with %s), %.1f %% of the bound",
                  100 * r.linkable.bound, r.linkable.linkable_agents.size(), r.coverage.size(),
                  r.linkable.world_agent.c_str(), 100 * r.linkable.coverage_of_bound);
    s += bound;
  } else {
    s += ", linkable bound unknown";
  }
  if (!apart.empty()) s += "; not in the world frame: " + apart;
  return s;
}

}  // namespace magist3r
