#include "magist3r/map/map_server.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numeric>
#include <set>

#include <Eigen/Dense>

#include "magist3r/geometry/lie.h"
#include "magist3r/geometry/voxel_grid.h"
#include "magist3r/util/check.h"
#include "magist3r/util/logging.h"
#include "magist3r/util/timer.h"

namespace magist3r {

SubmapMessage MakeSubmapMessage(const AgentMap& map, int index) {
  SubmapMessage m;
  m.agent = map.agent();
  m.submap = map.submap(index);
  m.agent_from_submap = map.WorldFromSubmap(index);
  for (const SubmapEdge& e : map.edges()) {
    if (e.source == index) {
      m.has_edge_to_previous = true;
      m.edge_to_previous = e;
    }
  }
  return m;
}

LoopDetectorOptions DefaultServerLoopOptions() {
  LoopDetectorOptions o;
  o.verification.min_inliers = 15;
  return o;
}

void MapServerOptions::Check() const {
  loop.Check();
  pose_graph.Check();
  aligner.Check();
  MAGIST3R_REQUIRE(merge == "points" || merge == "ricp" || merge == "joint",
                   "unknown inter-agent merge '", merge,
                   "' (option --merge): expected points, ricp or joint");
  MAGIST3R_REQUIRE(joint_frames_per_side >= 1, "--joint-frames must be >= 1, got ",
                   joint_frames_per_side);
  MAGIST3R_REQUIRE(optimize_every >= 0, "option optimize_every must be >= 0, got ", optimize_every);
  MAGIST3R_REQUIRE(min_link_loops >= 1, "option min_link_loops must be >= 1, got ", min_link_loops);
  MAGIST3R_REQUIRE(link_max_rotation_deg > 0 && link_max_scale_ratio > 0 &&
                       link_max_translation_relative > 0,
                   "options link_max_rotation_deg, link_max_scale_ratio and "
                   "link_max_translation_relative must be > 0");
}

std::string MapServerReport::Summary() const {
  std::string s;
  char buf[256];
  std::snprintf(buf, sizeof(buf),
                "  map server: %d submaps, %d loop candidates, %d verified, %d intra-agent and %d "
                "inter-agent loops accepted, %d optimisations (%.2f s)\n",
                submaps, candidates, verified, accepted_intra, accepted_inter, optimizations,
                optimization_seconds);
  s += buf;
  if (joint_windows > 0) {
    std::snprintf(buf, sizeof(buf), "  joint merge: %d joint windows predicted (%.2f s)\n",
                  joint_windows, joint_seconds);
    s += buf;
  }
  for (std::size_t c = 0; c < components.size(); ++c) {
    std::string names;
    for (const std::string& a : components[c]) names += (names.empty() ? "" : ", ") + a;
    std::snprintf(buf, sizeof(buf), "  component %zu%s: %s\n", c, c == 0 ? " (world)" : "",
                  names.c_str());
    s += buf;
  }
  if (components.size() > 1)
    s += "  components other than the world were never linked to it: they stay apart, in frames of their own\n";
  return s;
}

MapServer::MapServer(const MapServerOptions& options, std::shared_ptr<const GlobalDescriptor> descriptor,
                     JointPredictor joint)
    : options_(options), joint_(std::move(joint)) {
  options_.Check();
  MAGIST3R_REQUIRE(options_.merge != "joint" || joint_,
                   "--merge joint needs a point-map source that predicts windows of several "
                   "agents' frames (simulated or vggt)");
  detector_ = descriptor ? std::make_unique<LoopDetector>(options_.loop, std::move(descriptor))
                         : std::make_unique<LoopDetector>(options_.loop);
  if (options_.merge == "ricp") ricp_ = CreateSubmapAligner("ricp", options_.aligner);
  if (options_.merge == "joint") overlap_ = CreateSubmapAligner("overlap", options_.aligner);
  thread_ = std::thread([this] { Loop(); });
}

MapServer::~MapServer() {
  if (thread_.joinable()) {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      finishing_ = true;
    }
    cv_.notify_all();
    thread_.join();
  }
}

void MapServer::RegisterAgent(const std::string& agent) {
  std::lock_guard<std::mutex> lock(mutex_);
  MAGIST3R_CHECK(nodes_.empty() && inbox_.empty(), "agents register before the first submap");
  MAGIST3R_REQUIRE(!maps_.count(agent), "agent '", agent, "' is registered twice");
  agent_order_.push_back(agent);
  maps_.emplace(agent, AgentMap(agent));
}

void MapServer::Submit(SubmapMessage message) {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    MAGIST3R_CHECK(!finishing_ && !done_agents_.count(message.agent), "Submit after Finish");
    MAGIST3R_REQUIRE(maps_.count(message.agent), "map server: submap from unregistered agent '",
                     message.agent, "'");
    inbox_[message.agent].push_back(std::move(message));
  }
  cv_.notify_one();
}

void MapServer::FinishAgent(const std::string& agent) {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    done_agents_.insert(agent);
  }
  cv_.notify_one();
}

void MapServer::Loop() {
  for (;;) {
    SubmapMessage message;
    {
      std::unique_lock<std::mutex> lock(mutex_);
      // The agent whose turn it is: fewest processed submaps among the agents
      // that may still send some; wait for its next submap.
      const std::string* next = nullptr;
      bool all_exhausted = false;
      cv_.wait(lock, [&] {
        next = nullptr;
        all_exhausted = true;
        for (const std::string& a : agent_order_) {
          const bool done = finishing_ || done_agents_.count(a);
          const auto it = inbox_.find(a);
          const bool empty = it == inbox_.end() || it->second.empty();
          if (done && empty) continue;
          all_exhausted = false;
          if (next == nullptr || processed_[a] < processed_[*next]) next = &a;
        }
        // Every agent done and drained: stop only once Finish() says so (an
        // agent may still be about to register; the thread starts before).
        if (all_exhausted) return finishing_;
        const auto it = inbox_.find(*next);
        return it != inbox_.end() && !it->second.empty();
      });
      if (all_exhausted) return;
      std::deque<SubmapMessage>& box = inbox_[*next];
      message = std::move(box.front());
      box.pop_front();
      processed_[*next]++;
    }
    if (error_) continue;  // drain after an error
    try {
      Process(std::move(message));
    } catch (...) {
      error_ = std::current_exception();
    }
  }
}

void MapServer::Finish() {
  if (thread_.joinable()) {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      finishing_ = true;
    }
    cv_.notify_all();
    thread_.join();
  }
  if (error_) std::rethrow_exception(error_);
  if (options_.optimize && graph_.NumEdges() > 0 && since_optimization_ > 0) Optimize();
  UpdateComponents();
}

int MapServer::Find(int node) {
  while (parent_[node] != node) {
    parent_[node] = parent_[parent_[node]];
    node = parent_[node];
  }
  return node;
}

void MapServer::Link(int target_node, int source_node, const Sim3d& target_from_source) {
  const int rt = Find(target_node), rs = Find(source_node);
  if (rt == rs) return;
  const bool world_in_target = world_node_ >= 0 && Find(world_node_) == rt;
  const bool world_in_source = world_node_ >= 0 && Find(world_node_) == rs;
  // Move the component without the world (else the younger one) so the loop holds.
  const bool move_source = world_in_target || (!world_in_source && rs > rt);
  Sim3d T;
  int moved_root;
  if (move_source) {
    const Sim3d wanted = graph_.WorldFromNode(target_node) * target_from_source;
    T = wanted * graph_.WorldFromNode(source_node).Inverse();
    moved_root = rs;
  } else {
    const Sim3d wanted = graph_.WorldFromNode(source_node) * target_from_source.Inverse();
    T = wanted * graph_.WorldFromNode(target_node).Inverse();
    moved_root = rt;
  }
  for (int n = 0; n < graph_.NumNodes(); ++n)
    if (Find(n) == moved_root) graph_.SetWorldFromNode(n, T * graph_.WorldFromNode(n));
  parent_[moved_root] = move_source ? rt : rs;
}

double MapServer::FreeSpaceViolation(int fixed_root, int moved_root, const Sim3d& T) {
  std::int64_t agree = 0, violate = 0;
  auto check = [&](int root_points, const Sim3d& points_T, int root_views, const Sim3d& views_T) {
    for (int v = 0; v < graph_.NumNodes(); ++v) {
      if (Find(v) != root_views) continue;
      const Submap& view = maps_.at(nodes_[v].agent).submap(nodes_[v].submap);
      const DenseFrame* kf = view.Dense(view.Keyframe().frame);
      if (kf == nullptr || kf->depth.empty()) continue;
      const Sim3d submap_from_world = (views_T * graph_.WorldFromNode(v)).Inverse();
      const Rigid3d cam_from_submap = kf->submap_from_cam.Inverse();
      for (int n = 0; n < graph_.NumNodes(); ++n) {
        if (Find(n) != root_points) continue;
        const Submap& src = maps_.at(nodes_[n].agent).submap(nodes_[n].submap);
        const Sim3d to_submap = submap_from_world * points_T * graph_.WorldFromNode(n);
        const std::size_t step = std::max<std::size_t>(1, src.points.size() / 2000);
        for (std::size_t i = 0; i < src.points.size(); i += step) {
          const Eigen::Vector3d p = cam_from_submap * (to_submap * src.points.points[i].cast<double>());
          if (p.z() <= 0) continue;
          const Eigen::Vector2d uv = kf->camera.Project(p);
          const int x = static_cast<int>(std::lround(uv.x())), y = static_cast<int>(std::lround(uv.y()));
          if (x < 0 || y < 0 || x >= kf->depth.width || y >= kf->depth.height) continue;
          const float d = kf->depth.at(x, y);
          if (!(d > 0)) continue;
          const double tol = options_.free_space_tolerance * d;
          if (std::abs(p.z() - d) <= tol)
            ++agree;
          else if (p.z() < d - tol)
            ++violate;
        }
      }
    }
  };
  check(moved_root, T, fixed_root, Sim3d());
  check(fixed_root, Sim3d(), moved_root, T);
  const std::int64_t total = agree + violate;
  return total > 0 ? static_cast<double>(violate) / total : 0.0;
}

bool MapServer::ProposeLink(const PoseGraphEdge& edge, double reference_depth, LoopRecord* record) {
  // Where the loop puts the source's component in the target's component frame.
  auto hypothesis = [this](const PoseGraphEdge& e) {
    return graph_.WorldFromNode(e.target) * e.target_from_source *
           graph_.WorldFromNode(e.source).Inverse();
  };
  const int rt = Find(edge.target), rs = Find(edge.source);
  const Sim3d h = hypothesis(edge);
  std::vector<std::size_t> agreeing;
  for (std::size_t i = 0; i < pending_.size(); ++i) {
    const PendingLink& p = pending_[i];
    Sim3d hp;
    if (Find(p.edge.target) == rt && Find(p.edge.source) == rs) {
      hp = hypothesis(p.edge);
    } else if (Find(p.edge.target) == rs && Find(p.edge.source) == rt) {
      hp = hypothesis(p.edge).Inverse();
    } else {
      continue;
    }
    // Compare where both put the source's node (the target component's units).
    const Eigen::Vector3d at = h * graph_.WorldFromNode(edge.source).translation;
    const Eigen::Vector3d at_p = hp * graph_.WorldFromNode(edge.source).translation;
    const double scale = h.scale * graph_.WorldFromNode(edge.source).scale;
    const bool agree =
        RotationAngle(h.rotation, hp.rotation) < options_.link_max_rotation_deg * M_PI / 180 &&
        std::abs(std::log(h.scale / hp.scale)) < options_.link_max_scale_ratio &&
        (at - at_p).norm() < options_.link_max_translation_relative * reference_depth * scale;
    if (agree) agreeing.push_back(i);
  }
  if (static_cast<int>(agreeing.size()) + 1 < options_.min_link_loops) {
    pending_.push_back({edge, reference_depth});
    return false;
  }
  // h moves the source's component onto the target's.
  record->free_space_violation = FreeSpaceViolation(rt, rs, h);
  if (record->free_space_violation > options_.max_free_space_violation) {
    record->failure = StrCat("link refused: ", static_cast<int>(100 * record->free_space_violation),
                             "% of the points contradict what the other side saw");
    MAGIST3R_LOG(INFO) << "map server: " << record->failure;
    report_.refused_links++;
    for (std::size_t k = agreeing.size(); k-- > 0;) pending_.erase(pending_.begin() + agreeing[k]);
    return false;
  }
  Link(edge.target, edge.source, edge.target_from_source);
  graph_.AddEdge(edge);
  for (std::size_t i : agreeing) graph_.AddEdge(pending_[i].edge);
  // Drop the pending loops between the two (now one) components.
  const int root = Find(edge.target);
  pending_.erase(std::remove_if(pending_.begin(), pending_.end(),
                                [&](const PendingLink& p) {
                                  return Find(p.edge.target) == root && Find(p.edge.source) == root;
                                }),
                 pending_.end());
  return true;
}

void MapServer::Process(SubmapMessage message) {
  auto it = maps_.find(message.agent);
  MAGIST3R_REQUIRE(it != maps_.end(), "map server: submap from unregistered agent '",
                   message.agent, "'");
  AgentMap& map = it->second;
  const int local = message.submap.id;
  MAGIST3R_CHECK(local == map.NumSubmaps(), "agent ", message.agent, " sent submap ", local,
                 " after ", map.NumSubmaps());
  const bool metric = message.submap.metric_scale;

  // 1. Node and intra-agent edge.
  Sim3d world_from_node;
  int prev_node = -1;
  if (message.has_edge_to_previous) {
    prev_node = node_of_.at({message.agent, message.edge_to_previous.target});
    world_from_node = graph_.WorldFromNode(prev_node) * message.edge_to_previous.target_from_source;
  }
  const bool is_world = world_node_ < 0 && message.agent == agent_order_.front() && local == 0;
  const int node = graph_.AddNode(world_from_node, is_world, metric);
  if (is_world) world_node_ = node;
  nodes_.push_back({message.agent, local});
  parent_.push_back(node);
  node_of_[{message.agent, local}] = node;
  map.AddSubmap(std::move(message.submap), world_from_node, 0);
  map.mutable_submap(local).DropDenseExceptKeyframe();  // bounded memory per submap
  if (prev_node >= 0) {
    PoseGraphEdge e;
    e.target = prev_node;
    e.source = node;
    e.target_from_source = message.edge_to_previous.target_from_source;
    e.information = message.edge_to_previous.information;
    e.type = PoseGraphEdgeType::kIntraAgentMerge;
    graph_.AddEdge(e);
    parent_[node] = Find(prev_node);
  }
  report_.submaps++;

  // 2.-4. Loops.
  Timer t;
  const std::vector<DetectedLoop> detected = detector_->Process(map.submap(local));
  report_.detection_seconds += t.Seconds();
  bool new_loop = false;
  for (const DetectedLoop& d : detected) {
    report_.candidates++;
    LoopRecord rec;
    rec.query_agent = d.query_agent;
    rec.candidate_agent = d.candidate_agent;
    rec.query_submap = d.query_submap;
    rec.candidate_submap = d.candidate_submap;
    rec.score = d.score;
    rec.verified = d.verification.verified;
    rec.failure = d.verification.failure;
    rec.inliers = d.verification.num_inliers;
    const bool inter = d.query_agent != d.candidate_agent;
    if (rec.verified) report_.verified++;
    if (rec.verified && (inter || options_.intra_agent_loops)) {
      const int q = node_of_.at({d.query_agent, d.query_submap});
      const int c = node_of_.at({d.candidate_agent, d.candidate_submap});
      PoseGraphEdge e;
      e.target = q;
      e.source = c;
      e.type = inter ? PoseGraphEdgeType::kInterAgentLoop : PoseGraphEdgeType::kIntraAgentLoop;
      bool ok = true;
      t.Restart();
      if (options_.merge == "joint") {
        const SubmapAlignment a =
            JointAlign(maps_.at(d.query_agent).submap(d.query_submap),
                       maps_.at(d.candidate_agent).submap(d.candidate_submap),
                       d.verification.query_submap_from_candidate_submap);
        ok = a.success;
        if (!ok) rec.failure = "joint: " + a.failure;
        e.target_from_source = a.target_from_source;
        e.information = a.information;
      } else if (options_.merge == "ricp") {
        const SubmapAlignment a = ricp_->Align(maps_.at(d.query_agent).submap(d.query_submap),
                                               maps_.at(d.candidate_agent).submap(d.candidate_submap));
        ok = a.success;
        if (!ok) rec.failure = "ricp: " + a.failure;
        e.target_from_source = a.target_from_source;
        e.information = a.information;
      } else {
        e.target_from_source = d.verification.query_submap_from_candidate_submap;
        e.information = d.verification.information;
      }
      report_.merge_seconds += t.Seconds();
      if (ok) {
        rec.accepted = true;
        rec.query_from_candidate = e.target_from_source;
        (inter ? report_.accepted_inter : report_.accepted_intra)++;
        if (Find(q) != Find(c)) {
          const double depth = maps_.at(d.query_agent).submap(d.query_submap).median_depth;
          rec.linked_components = ProposeLink(e, depth, &rec);
          rec.pending = !rec.linked_components;
          if (rec.linked_components) {
            MAGIST3R_LOG(INFO) << "map server: loop " << d.query_agent << "/" << d.query_submap
                               << " <-> " << d.candidate_agent << "/" << d.candidate_submap
                               << " links two components (" << d.verification.num_inliers
                               << " inliers, free-space violation "
                               << static_cast<int>(100 * rec.free_space_violation) << "%)";
            new_loop = true;
          }
        } else {
          graph_.AddEdge(e);
          new_loop = true;
        }
      }
    }
    report_.loops.push_back(rec);
  }

  // 5. Optimise.
  since_optimization_++;
  if (options_.optimize && graph_.NumEdges() > 0 &&
      (new_loop || (options_.optimize_every > 0 && since_optimization_ >= options_.optimize_every)))
    Optimize();
  else
    for (int n = 0; n < graph_.NumNodes(); ++n)
      maps_.at(nodes_[n].agent).SetWorldFromSubmap(nodes_[n].submap, graph_.WorldFromNode(n));
}

namespace {

// The keyframe and the frames of `submap` nearest to it, up to `count`.
std::vector<int> JointFramesOf(const Submap& submap, int count) {
  std::vector<int> out{submap.Keyframe().frame};
  const int n = static_cast<int>(submap.frames.size());
  for (int step = 1; static_cast<int>(out.size()) < count && step < n; ++step) {
    for (int i : {submap.keyframe + step, submap.keyframe - step}) {
      if (i >= 0 && i < n && static_cast<int>(out.size()) < count) out.push_back(submap.frames[i].frame);
    }
  }
  return out;
}

// The joint prediction's frame `i` as a one-frame submap (frame id `frame`).
Submap JointView(const WindowPrediction& p, std::size_t i, int frame) {
  Submap s;
  s.metric_scale = p.metric_scale;
  const FramePrediction& f = p.frames[i];
  DenseFrame d;
  d.frame = frame;
  d.camera = f.camera;
  d.submap_from_cam = f.window_from_cam;
  d.depth = f.depth;
  d.confidence = f.confidence;
  d.point_map = f.point_map;
  s.dense.push_back(std::move(d));
  SubmapFrame sf;
  sf.frame = frame;
  sf.camera = f.camera;
  sf.submap_from_cam = f.window_from_cam;
  s.frames.push_back(sf);
  return s;
}

Eigen::Matrix<double, 7, 7> Covariance(const Eigen::Matrix<double, 7, 7>& information) {
  return information.completeOrthogonalDecomposition().pseudoInverse();
}

}  // namespace

SubmapAlignment MapServer::JointAlign(const Submap& query, const Submap& candidate,
                                      const Sim3d& feature_estimate) {
  SubmapAlignment out;
  JointWindowRequest request;
  request.window_index = 1000000 + report_.joint_windows;
  const std::vector<int> qf = JointFramesOf(query, options_.joint_frames_per_side);
  const std::vector<int> cf = JointFramesOf(candidate, options_.joint_frames_per_side);
  for (int f : qf) request.frames.push_back({query.agent, f});
  for (int f : cf) request.frames.push_back({candidate.agent, f});
  WindowPrediction p;
  Timer t;
  report_.joint_windows++;
  try {
    p = joint_(request);
  } catch (const Error& e) {
    out.failure = StrCat("the joint window could not be predicted: ", e.what());
    return out;
  }
  report_.joint_seconds += t.Seconds();
  if (p.frames.size() != request.frames.size()) {
    out.failure = StrCat("the source returned ", p.frames.size(), " frames for a joint window of ",
                         request.frames.size());
    return out;
  }
  for (FramePrediction& f : p.frames) SanitizePrediction(f);
  // Each side's keyframe in the joint frame J: query_from_J and candidate_from_J.
  const SubmapAlignment aq = overlap_->Align(query, JointView(p, 0, qf[0]));
  if (!aq.success) {
    out.failure = "query side: " + aq.failure;
    return out;
  }
  const SubmapAlignment ac = overlap_->Align(candidate, JointView(p, qf.size(), cf[0]));
  if (!ac.success) {
    out.failure = "candidate side: " + ac.failure;
    return out;
  }
  out.target_from_source = aq.target_from_source * ac.target_from_source.Inverse();
  // query_from_J Exp(d1) (candidate_from_J Exp(d2))^-1
  //   = query_from_candidate Exp(Ad(candidate_from_J) (d1 - d2)).
  const Eigen::Matrix<double, 7, 7> A = Sim3Adjoint(ac.target_from_source);
  const Eigen::Matrix<double, 7, 7> cov =
      A * (Covariance(aq.information) + Covariance(ac.information)) * A.transpose();
  out.information = Covariance(cov);
  out.information = 0.5 * (out.information + out.information.transpose()).eval();
  out.num_correspondences = std::min(aq.num_correspondences, ac.num_correspondences);
  out.num_inliers = std::min(aq.num_inliers, ac.num_inliers);
  out.rms = std::max(aq.rms, ac.rms);
  out.relative_rms = std::max(aq.relative_rms, ac.relative_rms);
  if (options_.joint_check_features) {
    const Sim3d& j = out.target_from_source;
    const double rot_deg = RotationAngle(j.rotation, feature_estimate.rotation) * 180 / M_PI;
    const double dscale = std::abs(std::log(j.scale / feature_estimate.scale));
    // Where each puts the candidate's keyframe camera, relative to the query's depth.
    const Eigen::Vector3d c = candidate.Keyframe().submap_from_cam.translation;
    const double dt = (j * c - feature_estimate * c).norm() /
                      std::max(1e-9, query.median_depth > 0 ? query.median_depth : 1.0);
    if (rot_deg > options_.link_max_rotation_deg || dscale > options_.link_max_scale_ratio ||
        dt > options_.link_max_translation_relative) {
      out.failure = StrCat("the joint estimate disagrees with the verified feature matches (",
                           static_cast<int>(std::lround(rot_deg)), " deg, scale ",
                           std::exp(dscale), "x, ", dt, " of the depth apart)");
      return out;
    }
  }
  out.success = true;
  return out;
}

void MapServer::Optimize() {
  Timer t;
  report_.last_optimization = OptimizePoseGraph(options_.pose_graph, &graph_);
  report_.optimizations++;
  report_.optimization_seconds += t.Seconds();
  since_optimization_ = 0;
  for (int n = 0; n < graph_.NumNodes(); ++n)
    maps_.at(nodes_[n].agent).SetWorldFromSubmap(nodes_[n].submap, graph_.WorldFromNode(n));
}

void MapServer::UpdateComponents() {
  std::map<int, int> index_of_root;
  std::vector<int> roots;
  // Component 0 holds the world node; the others follow in node order.
  if (world_node_ >= 0) {
    index_of_root[Find(world_node_)] = 0;
    roots.push_back(Find(world_node_));
  }
  for (int n = 0; n < graph_.NumNodes(); ++n) {
    const int r = Find(n);
    if (!index_of_root.count(r)) {
      index_of_root[r] = static_cast<int>(roots.size());
      roots.push_back(r);
    }
  }
  component_of_node_.assign(graph_.NumNodes(), 0);
  report_.components.assign(roots.size(), {});
  std::vector<std::set<std::string>> seen(roots.size());
  for (int n = 0; n < graph_.NumNodes(); ++n) {
    const int c = index_of_root[Find(n)];
    component_of_node_[n] = c;
    if (seen[c].insert(nodes_[n].agent).second) report_.components[c].push_back(nodes_[n].agent);
  }
}

const AgentMap& MapServer::agent_map(const std::string& agent) const {
  auto it = maps_.find(agent);
  MAGIST3R_REQUIRE(it != maps_.end(), "map server: unknown agent '", agent, "'");
  return it->second;
}

int MapServer::ComponentOf(const std::string& agent, int submap) const {
  return component_of_node_.at(node_of_.at({agent, submap}));
}

bool MapServer::InWorld(const std::string& agent) const { return !SubmapsIn(agent, 0).empty(); }

std::vector<int> MapServer::SubmapsIn(const std::string& agent, int component) const {
  std::vector<int> out;
  const AgentMap& map = agent_map(agent);
  for (int s = 0; s < map.NumSubmaps(); ++s)
    if (ComponentOf(agent, s) == component) out.push_back(s);
  return out;
}

PointCloud MapServer::WorldCloud(double voxel) const {
  PointCloud all;
  for (const std::string& agent : agent_order_) all.Append(agent_map(agent).CloudOf(SubmapsIn(agent, 0), 0));
  if (voxel > 0 && !all.empty()) return VoxelDownsample(all, voxel);
  return all;
}

}  // namespace magist3r
