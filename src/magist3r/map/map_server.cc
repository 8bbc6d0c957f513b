#include "magist3r/map/map_server.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <set>

#include "magist3r/geometry/rigid3d.h"
#include "magist3r/geometry/voxel_grid.h"
#include "magist3r/util/check.h"
#include "magist3r/util/logging.h"
#include "magist3r/util/timer.h"

namespace magist3r {

LoopDetectorOptions DefaultServerLoopOptions() {
  LoopDetectorOptions o;
  o.verification.min_inliers = 15;
  return o;
}

AlignerOptions DefaultCloudAlignerOptions() {
  AlignerOptions o;
  o.ricp_voxel_relative = 0.1;
  o.ricp_refine_voxel_relative = 0.05;
  o.ricp_max_iterations = 2000;
  return o;
}

void MapServerOptions::Check() const {
  loop.Check();
  pose_graph.Check();
  merger.Check();
  linker.Check();
  free_space.Check();
  scheduler.Check();
  cloud_aligner.Check();
  icp_refine.Check();
  MAGIST3R_REQUIRE(revalidate_links_every >= 0, "--revalidate-links must be >= 0, got ", revalidate_links_every);
  MAGIST3R_REQUIRE(revalidate_below_loops >= 1, "--revalidate-below-loops must be >= 1, got ", revalidate_below_loops);
  MAGIST3R_REQUIRE(local_optimization_iterations >= 1, "local_optimization_iterations must be >= 1, got ",
                   local_optimization_iterations);
  MAGIST3R_REQUIRE(local_optimization_nodes >= 0, "--local-optimization-nodes must be >= 0, got ",
                   local_optimization_nodes);
  MAGIST3R_REQUIRE(loop_proposals >= 0, "--loop-proposals must be >= 0, got ", loop_proposals);
  MAGIST3R_REQUIRE(proposal_radius_relative > 0, "--proposal-radius must be > 0, got ", proposal_radius_relative);
  MAGIST3R_REQUIRE(proposal_prior_radius >= 0 && proposal_prior_radius < 1,
                   "--proposal-prior-radius must be in [0, 1), got ", proposal_prior_radius);
  MAGIST3R_REQUIRE(proposal_max_angle_deg > 0 && proposal_max_angle_deg < 180,
                   "--proposal-max-angle must be in (0, 180) degrees, got ", proposal_max_angle_deg);
  MAGIST3R_REQUIRE(cloud_max_per_query >= 0, "--cloud-max-per-query must be >= 0, got ",
                   cloud_max_per_query);
  MAGIST3R_REQUIRE(optimize_every >= 0, "option optimize_every must be >= 0, got ", optimize_every);
  MAGIST3R_REQUIRE(loop_optimize_interval >= 0 && loop_optimize_interval <= 1000000,
                   "--optimize-loop-interval must be in [0, 1000000], got ", loop_optimize_interval);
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
  if (refused_links > 0 || rejected_loops > 0 || undone_links > 0) {
    std::snprintf(buf, sizeof(buf),
                  "  linking: %d inter-agent loops rejected by PCM, %d links refused by the free-space check, %d "
                  "undone as ambiguous\n",
                  rejected_loops, refused_links, undone_links);
    s += buf;
  }
  if (proposals_tried > 0) {
    std::snprintf(buf, sizeof(buf), "  loop proposals (--loop-proposals): %d pairs tried, %d verified\n", proposals_tried,
                  proposals_verified);
    s += buf;
  }
  if (optimizations > 0 && !last_optimization.edge_stats.empty()) {
    s += "  pose graph calibration (variance factor = chi-square / redundancy of the inlier edges, 1 = "
         "calibrated):";
    for (const PoseGraphEdgeStats& st : last_optimization.edge_stats) {
      if (st.variance_factor > 0)
        std::snprintf(buf, sizeof(buf), " %s %.2f (%d edges)", PoseGraphEdgeTypeName(st.type), st.variance_factor,
                      st.inliers);
      else
        std::snprintf(buf, sizeof(buf), " %s n/a", PoseGraphEdgeTypeName(st.type));
      s += buf;
    }
    s += "\n";
    if (calibration_rounds > 0) {
      s += "  informations recalibrated (--calibrate-information) in ";
      s += std::to_string(calibration_rounds) + " rounds, divided by:";
      for (int t = 0; t < kNumPoseGraphEdgeTypes; ++t) {
        if (information_factors[t] <= 0) continue;
        std::snprintf(buf, sizeof(buf), " %s %.2f", PoseGraphEdgeTypeName(static_cast<PoseGraphEdgeType>(t)),
                      information_factors[t]);
        s += buf;
      }
      s += "\n";
    }
  }
  if (joint_windows > 0) {
    std::snprintf(buf, sizeof(buf), "  joint merge: %d joint windows predicted (%.2f s)\n",
                  joint_windows, joint_seconds);
    s += buf;
    if (joint_fallbacks > 0) {
      std::snprintf(buf, sizeof(buf), "  joint merge: %d loops on the points estimate (the joint one failed)\n",
                    joint_fallbacks);
      s += buf;
    }
  }
  if (magma_merges > 0) {
    std::snprintf(buf, sizeof(buf), "  magma merge: %d MAGMA registrations (%.2f s in the networks)\n", magma_merges,
                  magma_seconds);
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
                     JointPredictor joint, MagmaPredictor magma)
    : options_(options),
      validator_(options.free_space),
      linker_(options.linker, &graph_),
      scheduler_(options.scheduler) {
  options_.Check();
  merger_ = CreateLoopMerger(options_.merge, options_.merger, std::move(joint), std::move(magma));
  if (options_.cloud_verification) cloud_aligner_ = CreateSubmapAligner("ricp", options_.cloud_aligner);
  detector_ = descriptor ? std::make_unique<LoopDetector>(options_.loop, std::move(descriptor))
                         : std::make_unique<LoopDetector>(options_.loop);
  thread_ = std::thread([this] { Loop(); });
}

MapServer::~MapServer() {
  if (thread_.joinable()) {
    scheduler_.Close();
    thread_.join();
  }
}

void MapServer::RegisterAgent(const std::string& agent) { scheduler_.Register(agent); }

namespace {

bool Finite(const Sim3d& T) {
  return std::isfinite(T.scale) && T.scale > 0 && T.rotation.coeffs().allFinite() &&
         T.translation.allFinite();
}

}  // namespace

void MapServer::Submit(SubmapMessage message) {
  CheckMessage(message);
  scheduler_.Push(std::move(message));
}

void MapServer::CheckMessage(const SubmapMessage& message) const {
  // Everything about the message that does not need the server's state is
  // checked here, in the caller's thread: remote input is refused with an
  // error, never aborts the server.
  const std::string& a = message.agent;
  const int id = message.submap.id;
  MAGIST3R_REQUIRE(Finite(message.agent_from_submap), "map server: submap ", id, " of agent '", a,
                   "': field agent_from_submap is not a finite Sim(3) with positive scale");
  MAGIST3R_REQUIRE(message.submap.agent.empty() || message.submap.agent == a, "map server: submap ", id,
                   " of agent '", a, "': field submap.agent is '", message.submap.agent, "'");
  MAGIST3R_REQUIRE(!message.submap.frames.empty(), "map server: submap ", id, " of agent '", a,
                   "': field submap.frames is empty");
  MAGIST3R_REQUIRE(message.submap.keyframe >= 0 &&
                       message.submap.keyframe < static_cast<int>(message.submap.frames.size()),
                   "map server: submap ", id, " of agent '", a, "': field submap.keyframe ",
                   message.submap.keyframe, " is not one of its ", message.submap.frames.size(), " frames");
  if (message.features) {
    MAGIST3R_REQUIRE(message.features->other_views.size() <= 7, "map server: submap ", id, " of agent '", a,
                     "': field features.other_views has ", message.features->other_views.size(),
                     " views, at most 7");
    for (int v = 0; v < message.features->NumViews(); ++v) {
      const KeyframeFeatures& f = message.features->View(v);
      const std::string field = v == 0 ? "features" : StrCat("features.other_views[", v - 1, "]");
      MAGIST3R_REQUIRE(f.orb.descriptors.size() == f.orb.keypoints.size() && f.points.size() == f.orb.keypoints.size(),
                       "map server: submap ", id, " of agent '", a, "': field ", field, " has ", f.orb.keypoints.size(),
                       " keypoints but ", f.orb.descriptors.size(), " descriptors and ", f.points.size(), " points");
      MAGIST3R_REQUIRE(v == 0 || f.other_views.empty(), "map server: submap ", id, " of agent '", a, "': field ",
                       field, " has other views of its own");
    }
    MAGIST3R_REQUIRE(message.descriptor.dimension == detector_->descriptor().dimension() &&
                         (message.descriptor.indices.empty() ||
                          message.descriptor.indices.size() == message.descriptor.values.size()),
                     "map server: submap ", id, " of agent '", a, "': field descriptor has dimension ",
                     message.descriptor.dimension, ", the server's descriptor '", detector_->descriptor().name(),
                     "' has ", detector_->descriptor().dimension(), " (another vocabulary?)");
    for (std::uint32_t i : message.descriptor.indices)
      MAGIST3R_REQUIRE(static_cast<int>(i) < message.descriptor.dimension, "map server: submap ", id,
                       " of agent '", a, "': field descriptor has index ", i, " outside its dimension");
  } else {
    const DenseFrame* kf = message.submap.Dense(message.submap.Keyframe().frame);
    MAGIST3R_REQUIRE(kf != nullptr && !kf->rgb.empty() && !kf->point_map.empty(), "map server: submap ", id,
                     " of agent '", a, "': field features is absent and the keyframe has no colour and point map "
                     "to compute them from");
  }
  if (options_.merge == MergeStrategy::kJoint) {
    const DenseFrame* kf = message.submap.Dense(message.submap.Keyframe().frame);
    MAGIST3R_REQUIRE(kf != nullptr && !kf->point_map.empty(), "map server: submap ", id, " of agent '", a,
                     "': field submap.dense lacks the keyframe's point map, which the joint merge needs");
  }
  if (message.has_edge_to_previous) {
    const SubmapEdge& e = message.edge_to_previous;
    MAGIST3R_REQUIRE(e.source == id && e.target == id - 1, "map server: submap ", id, " of agent '", a,
                     "': field edge_to_previous joins ", e.target, " -> ", e.source, ", expected ", id - 1,
                     " -> ", id);
    MAGIST3R_REQUIRE(Finite(e.target_from_source) && e.information.allFinite(), "map server: submap ", id,
                     " of agent '", a, "': field edge_to_previous is not finite");
  }
}

bool MapServer::TrySubmit(SubmapMessage& message) {
  CheckMessage(message);
  return scheduler_.TryPush(message);
}

MessageOptions MapServer::MessageNeeds() const {
  MessageOptions o;
  o.descriptor = detector_->shared_descriptor();
  o.orb = options_.loop.orb;
  o.keyframe_dense = options_.merge == MergeStrategy::kJoint;
  o.keyframe_depth_width = options_.free_space.depth_width;
  return o;
}

void MapServer::FinishAgent(const std::string& agent) { scheduler_.FinishAgent(agent); }

void MapServer::Loop() {
  for (;;) {
    std::optional<std::pair<SubmapMessage, ScheduleEntry>> next;
    try {
      next = scheduler_.Next();
    } catch (...) {
      // A replayed order that cannot be followed: stop serving.
      if (!error_) error_ = std::current_exception();
      return;
    }
    if (!next) return;
    // Agents that joined since: the server thread's own copies.
    const std::vector<std::string> agents = scheduler_.agents();
    for (std::size_t i = server_agents_.size(); i < agents.size(); ++i) {
      server_agents_.push_back(agents[i]);
      maps_.emplace(agents[i], AgentMap(agents[i]));
    }
    if (world_agent_.empty() && !server_agents_.empty()) world_agent_ = server_agents_.front();
    if (error_) continue;  // drain after an error
    clock_ = next->second.clock;
    try {
      Timer timer;
      Process(std::move(next->first));
      report_.process_seconds.push_back(timer.Seconds());
    } catch (...) {
      error_ = std::current_exception();
    }
  }
}

void MapServer::Finish() {
  if (thread_.joinable()) {
    scheduler_.Close();
    thread_.join();
  }
  if (error_) std::rethrow_exception(error_);
  // Links still held back for evidence are decided on every view there is.
  RetryDeferredLinks(/*final=*/true);
  // The final optimisation, with the calibration report (each edge type's
  // variance factor) and, when asked, the informations recalibrated.
  if (options_.optimize && graph_.NumEdges() > 0) Optimize(/*final=*/true);
  UpdateComponents();
  Publish();
  report_.bytes_received = scheduler_.bytes_received();
  report_.max_submap_bytes = scheduler_.max_message_bytes();
  report_.order = scheduler_.log();
  report_.blocked_submits = scheduler_.blocked_pushes();
}

void MapServer::Publish() {
  std::map<std::string, PublishedPoses> snapshot;
  const int world_root = world_node_ >= 0 ? linker_.Find(world_node_) : -1;
  for (int n = 0; n < graph_.NumNodes(); ++n) {
    PublishedPoses& p = snapshot[nodes_[n].agent];
    const std::size_t s = static_cast<std::size_t>(nodes_[n].submap);
    if (p.world_from_submap.size() <= s) {
      p.world_from_submap.resize(s + 1);
      p.in_world.resize(s + 1, false);
    }
    p.world_from_submap[s] = graph_.WorldFromNode(n);
    p.in_world[s] = linker_.Find(n) == world_root;
  }
  // Verified loops: a record's state changes after it was made (PCM enters
  // pending loops later), so every verified one is copied again.
  std::vector<LoopRecord> loops;
  for (const LoopRecord& r : report_.loops)
    if (r.verified) loops.push_back(r);
  std::lock_guard<std::mutex> lock(published_mutex_);
  published_loops_ = std::move(loops);
  ++publications_;
  for (auto& [agent, p] : snapshot) {
    p.version = publications_;
    p.clock = clock_;
    published_[agent] = std::move(p);
  }
}

PublishedPoses MapServer::Poses(const std::string& agent) const {
  std::lock_guard<std::mutex> lock(published_mutex_);
  const auto it = published_.find(agent);
  return it == published_.end() ? PublishedPoses{} : it->second;
}

std::vector<LoopRecord> MapServer::VerifiedLoops() const {
  std::lock_guard<std::mutex> lock(published_mutex_);
  return published_loops_;
}

int MapServer::AgentIndex(const std::string& agent) const {
  const auto it = std::find(server_agents_.begin(), server_agents_.end(), agent);
  MAGIST3R_CHECK(it != server_agents_.end(), "unknown agent ", agent);
  return static_cast<int>(it - server_agents_.begin());
}

LinkView MapServer::ViewOf(int node) const {
  LinkView v{&maps_.at(nodes_[node].agent).submap(nodes_[node].submap), graph_.WorldFromNode(node)};
  // The other views of its loop features (--loop-views) take part when the
  // check is asked to use them; otherwise the database is not looked up.
  if (!options_.free_space.use_other_views) return v;
  const KeyframeEntry* e = detector_->database().Find(nodes_[node].agent, nodes_[node].submap);
  if (e != nullptr && e->features) v.features = e->features.get();
  return v;
}

LinkCheck MapServer::ValidateLink(int fixed_root, int moved_root, const Sim3d& T, int fixed_node,
                                  int moved_node) const {
  std::vector<LinkView> fixed, moved;
  for (int n = 0; n < graph_.NumNodes(); ++n) {
    const int r = linker_.Find(n);
    if (r != fixed_root && r != moved_root) continue;
    (r == fixed_root ? fixed : moved).push_back(ViewOf(n));
  }
  const LinkValidation v = validator_.Validate(fixed, moved, T, graph_.WorldFromNode(fixed_node).translation,
                                               graph_.WorldFromNode(moved_node).translation);
  LinkCheck c;
  c.ok = v.ok;
  c.violation = v.violation;
  c.worst_view_violation = v.worst_view_violation;
  c.failure = v.failure;
  c.views_fixed = v.views_fixed;
  c.views_moved = v.views_moved;
  c.self_violation = v.self_violation;
  return c;
}

bool MapServer::HandleLinkingLoop(const PoseGraphEdge& edge, double reference_depth, int record) {
  LoopRecord& rec = report_.loops[record];
  InterAgentLoop loop;
  loop.edge = edge;
  loop.target_agent = AgentIndex(rec.query_agent);
  loop.source_agent = AgentIndex(rec.candidate_agent);
  loop.reference_depth = reference_depth;
  loop.id = record;
  loop.from_other_views = rec.query_view != 0 || rec.candidate_view != 0;
  return ApplyLinkDecision(linker_.AddLoop(loop, LinkValidatorFn()), record);
}

ComponentLinker::Validator MapServer::LinkValidatorFn() const {
  return [this](int f, int m, const Sim3d& T, int fn, int mn) { return ValidateLink(f, m, T, fn, mn); };
}

bool MapServer::RetryDeferredLinks(bool final) {
  bool entered = false;
  for (const auto& [id, d] : linker_.RetryDeferred(LinkValidatorFn(), final)) {
    const LoopRecord& r = report_.loops[id];
    MAGIST3R_LOG(INFO) << "map server: " << (d.after_refusal ? "refused" : "held-back") << " link of loop "
                       << r.query_agent << "/" << r.query_submap << " <-> " << r.candidate_agent << "/"
                       << r.candidate_submap << " proposed again"
                       << (final ? " at the end" : "") << ": " << LinkOutcomeName(d.outcome)
                       << (d.reason.empty() ? "" : " (" + d.reason + ")");
    report_.link_retries++;
    if (d.after_refusal) report_.refused_link_retries++;
    if (ApplyLinkDecision(d, id)) entered = true;
  }
  return entered;
}

bool MapServer::ApplyLinkDecision(const LinkDecision& d, int record) {
  LoopRecord& rec = report_.loops[record];
  rec.free_space_violation = d.check.violation;
  rec.free_space_worst_view = d.check.worst_view_violation;
  rec.free_space_self_violation = d.check.self_violation;
  for (int id : d.entered) {
    LoopRecord& r = report_.loops[id];
    r.in_graph = true;
    r.pending = false;
    r.failure.clear();  // the "waits for loops that agree" of an earlier decision
    changed_nodes_.push_back(node_of_.at({r.query_agent, r.query_submap}));
    changed_nodes_.push_back(node_of_.at({r.candidate_agent, r.candidate_submap}));
  }
  switch (d.outcome) {
    case LinkOutcome::kLinked:
      rec.linked_components = true;
      MAGIST3R_LOG(INFO) << "map server: loop " << rec.query_agent << "/" << rec.query_submap << " <-> "
                         << rec.candidate_agent << "/" << rec.candidate_submap << " links two components ("
                         << rec.inliers << " inliers, " << d.clique << " consistent loops, free-space violation "
                         << static_cast<int>(100 * d.check.violation) << "%)";
      break;
    case LinkOutcome::kAdded:
      break;
    case LinkOutcome::kPending:
      rec.pending = true;
      rec.failure = d.reason;
      break;
    case LinkOutcome::kRejected:
      rec.rejected = true;
      rec.failure = d.reason;
      report_.rejected_loops++;
      MAGIST3R_LOG(INFO) << "map server: loop " << rec.query_agent << "/" << rec.query_submap << " <-> "
                         << rec.candidate_agent << "/" << rec.candidate_submap << " rejected (" << d.reason << ")";
      break;
    case LinkOutcome::kRefused:
      rec.failure = d.reason;
      report_.refused_links++;
      MAGIST3R_LOG(INFO) << "map server: " << d.reason;
      break;
    case LinkOutcome::kUnlinked: {
      rec.pending = true;
      rec.failure = d.reason;
      report_.undone_links++;
      // The linker's loops of the two sides wait again; an intra-agent loop
      // between them is out of the graph.
      for (int id : d.left) {
        LoopRecord& r = report_.loops[id];
        r.in_graph = r.rejected = false;
        r.pending = true;
        r.failure = "waits again: the link between its sides was undone as ambiguous";
      }
      TakeOutOfGraph(d.removed, "left the graph: the link between its sides was undone as ambiguous");
      MAGIST3R_LOG(INFO) << "map server: loop " << rec.query_agent << "/" << rec.query_submap << " <-> "
                         << rec.candidate_agent << "/" << rec.candidate_submap << ": " << d.reason << " ("
                         << d.removed.size() << " edges out of the graph)";
      return true;
    }
  }
  return !d.entered.empty();
}

void MapServer::TakeOutOfGraph(const std::vector<PoseGraphEdge>& removed, const std::string& reason) {
  for (const PoseGraphEdge& e : removed) {
    changed_nodes_.push_back(e.target);
    changed_nodes_.push_back(e.source);
  }
  for (LoopRecord& r : report_.loops) {
    if (!r.in_graph) continue;
    const int q = node_of_.at({r.query_agent, r.query_submap}), c = node_of_.at({r.candidate_agent, r.candidate_submap});
    if (std::any_of(removed.begin(), removed.end(), [&](const PoseGraphEdge& e) {
          return (e.target == q && e.source == c) || (e.target == c && e.source == q);
        })) {
      r.in_graph = false;
      r.failure = reason;
    }
  }
}

bool MapServer::FindLoopEnds(const DetectedLoop& d, LoopEnds* e) const {
  e->query_keyframe = detector_->database().Find(d.query_agent, d.query_submap);
  e->candidate_keyframe = detector_->database().Find(d.candidate_agent, d.candidate_submap);
  if (e->query_keyframe == nullptr || e->candidate_keyframe == nullptr || !e->query_keyframe->features ||
      !e->candidate_keyframe->features)
    return false;
  e->query = &maps_.at(d.query_agent).submap(d.query_submap);
  e->candidate = &maps_.at(d.candidate_agent).submap(d.candidate_submap);
  return true;
}

void MapServer::VerifyOnClouds(DetectedLoop* d) {
  LoopEnds e;
  if (!FindLoopEnds(*d, &e)) return;
  Timer t;
  report_.cloud_tried++;
  const SubmapAlignment a = cloud_aligner_->Align(*e.query, *e.candidate);
  if (a.success) {
    LoopVerification v;
    v.query_submap_from_candidate_submap = a.target_from_source;
    v.information = a.information;
    v.from_clouds = true;
    v.num_inliers = a.num_inliers;
    v.rms = a.rms;
    v.relative_rms = a.relative_rms;
    if (CheckLoopDenseConsistency(*e.query_keyframe->features, *e.candidate_keyframe->features,
                                  options_.loop.verification, &v)) {
      d->verification = v;
      report_.cloud_verified++;
    } else {
      d->verification.failure += StrCat("; on the clouds: ", v.failure);
    }
  } else {
    d->verification.failure += StrCat("; on the clouds: ", a.failure);
  }
  report_.cloud_seconds += t.Seconds();
}

void MapServer::RefineOnClouds(DetectedLoop* d, LoopRecord* rec) {
  LoopEnds e;
  if (d->verification.from_clouds || !FindLoopEnds(*d, &e)) return;
  Timer t;
  report_.icp_tried++;
  const Sim3d initial = d->verification.query_submap_from_candidate_submap;
  const SubmapAlignment a = RefineAlignmentIcp(*e.query, *e.candidate, initial, options_.icp_refine);
  if (a.success) {
    LoopVerification v = d->verification;
    v.query_submap_from_candidate_submap = a.target_from_source;
    v.information = a.information;
    // The dense check of the views the feature estimate came from.
    if (CheckLoopDenseConsistency(e.query_keyframe->features->View(v.query_view),
                                  e.candidate_keyframe->features->View(v.candidate_view),
                                  options_.loop.verification, &v)) {
      rec->icp_correction_deg = RotationAngle(a.target_from_source.rotation, initial.rotation) * 180 / M_PI;
      rec->icp_refined = true;
      d->verification = v;
      report_.icp_refined++;
    } else {
      rec->icp_failure = StrCat("ICP refinement: the refined estimate failed the dense check (", v.failure, ")");
    }
  } else {
    rec->icp_failure = a.failure;
  }
  report_.icp_seconds += t.Seconds();
}

void MapServer::RevalidateLinks() {
  for (const ProvisionalLink& p : linker_.ProvisionalLinks()) {
    if (p.loops >= options_.revalidate_below_loops) continue;
    const int submaps = static_cast<int>(p.fixed_nodes.size() + p.moved_nodes.size());
    auto [it, fresh] = link_checked_submaps_.try_emplace(p.index, submaps);
    if (fresh || submaps - it->second < options_.revalidate_links_every) continue;
    it->second = submaps;
    std::vector<LinkView> fixed, moved;
    for (int n : p.fixed_nodes) fixed.push_back(ViewOf(n));
    for (int n : p.moved_nodes) moved.push_back(ViewOf(n));
    // Both sides are in the world frame already: the link's transform is the identity.
    const LinkValidation v = validator_.Validate(fixed, moved, Sim3d(), graph_.WorldFromNode(p.fixed_node).translation,
                                                 graph_.WorldFromNode(p.moved_node).translation);
    report_.revalidations++;
    MAGIST3R_LOG(INFO) << "map server: link of " << nodes_[p.fixed_node].agent << "/" << nodes_[p.fixed_node].submap
                       << " and " << nodes_[p.moved_node].agent << "/" << nodes_[p.moved_node].submap
                       << " checked again on " << v.views_fixed << " + " << v.views_moved
                       << " views: free-space violation " << v.violation << ", worst view " << v.worst_view_violation;
    if (v.ok) continue;
    const LinkDecision d = linker_.UndoRefutedLink(p.index);
    report_.refuted_links++;
    const std::string reason = StrCat("the free-space check refused the link on later views (", v.failure, ")");
    for (int id : d.left) {
      LoopRecord& r = report_.loops[id];
      r.in_graph = r.pending = false;
      r.rejected = true;
      r.failure = reason;
    }
    TakeOutOfGraph(d.removed, reason);
    MAGIST3R_LOG(INFO) << "map server: link of " << nodes_[p.fixed_node].agent << "/" << nodes_[p.fixed_node].submap
                       << " and " << nodes_[p.moved_node].agent << "/" << nodes_[p.moved_node].submap
                       << " undone: " << reason << " (" << d.removed.size() << " edges out of the graph)";
    return;  // the links' sides changed: the others wait for the next submap
  }
}

bool MapServer::HandleCandidate(DetectedLoop& d, int proposed_by) {
  const bool inter = d.query_agent != d.candidate_agent;
  const int qn = node_of_.at({d.query_agent, d.query_submap}), cn = node_of_.at({d.candidate_agent, d.candidate_submap});
  if (options_.loop_proposals > 0) tried_pairs_.insert({std::min(qn, cn), std::max(qn, cn)});
  LoopRecord rec;
  rec.query_agent = d.query_agent;
  rec.candidate_agent = d.candidate_agent;
  rec.query_submap = d.query_submap;
  rec.candidate_submap = d.candidate_submap;
  rec.score = d.score;
  rec.verified = d.verification.verified;
  rec.failure = d.verification.failure;
  rec.inliers = d.verification.num_inliers;
  rec.query_view = d.verification.query_view;
  rec.candidate_view = d.verification.candidate_view;
  rec.cloud_verified = d.verification.verified && d.verification.from_clouds;
  rec.proposed_by = proposed_by;
  if (rec.verified) report_.verified++;
  const int record = static_cast<int>(report_.loops.size());
  report_.loops.push_back(rec);
  if (!rec.verified || !(inter || options_.intra_agent_loops)) return false;
  if (options_.loop_icp_refine) RefineOnClouds(&d, &report_.loops[record]);
  const Submap& query = maps_.at(d.query_agent).submap(d.query_submap);
  const Submap& candidate = maps_.at(d.candidate_agent).submap(d.candidate_submap);
  Timer t;
  const LoopMergeResult m = merger_->Merge({&query, &candidate, &d.verification});
  report_.merge_seconds += t.Seconds();
  LoopRecord& r = report_.loops[record];
  if (!m.success) {
    r.failure = m.failure;
    return false;
  }
  PoseGraphEdge e;
  e.target = qn;
  e.source = cn;
  e.type = inter ? PoseGraphEdgeType::kInterAgentLoop : PoseGraphEdgeType::kIntraAgentLoop;
  e.target_from_source = m.query_from_candidate;
  e.information = m.information;
  r.accepted = true;
  r.merge_fallback = m.fallback;
  r.query_from_candidate = e.target_from_source;
  (inter ? report_.accepted_inter : report_.accepted_intra)++;
  if (inter || !linker_.SameComponent(e.target, e.source)) {
    // Between agents, or between two segments of one agent: the linker.
    return HandleLinkingLoop(e, query.median_depth, record);
  } else {
    // An intra-agent loop inside one component (the robust loss guards it).
    graph_.AddEdge(e);
    r.in_graph = true;
    changed_nodes_.push_back(e.target);
    changed_nodes_.push_back(e.source);
    return true;
  }
}

bool MapServer::ProposeLoops(int record) {
  const LoopRecord& r = report_.loops[record];
  if (!r.pending || r.query_agent == r.candidate_agent) return false;
  const int qn = node_of_.at({r.query_agent, r.query_submap}), cn = node_of_.at({r.candidate_agent, r.candidate_submap});
  const int rq = linker_.Find(qn), rc = linker_.Find(cn);
  if (rq == rc) return false;  // waits inside a linked component
  // Where the loop puts the candidate's component in the query's frame.
  const Sim3d hypothesis = graph_.WorldFromNode(qn) * r.query_from_candidate * graph_.WorldFromNode(cn).Inverse();
  const double reference = maps_.at(r.query_agent).submap(r.query_submap).median_depth * graph_.WorldFromNode(qn).scale;
  const double radius = options_.proposal_radius_relative * reference;
  const double cos_max = std::cos(options_.proposal_max_angle_deg * M_PI / 180);
  // A node's submap where the hypothesis puts it (the query's side stays).
  auto placed = [&](int n) { return linker_.Find(n) == rc ? hypothesis * graph_.WorldFromNode(n) : graph_.WorldFromNode(n); };
  struct Camera {
    int node;
    Eigen::Vector3d centre, axis;
  };
  std::vector<Camera> side_q, side_c;
  for (int n = 0; n < graph_.NumNodes(); ++n) {
    const int root = linker_.Find(n);
    if (root != rq && root != rc) continue;
    const Rigid3d& kf = maps_.at(nodes_[n].agent).submap(nodes_[n].submap).Keyframe().submap_from_cam;
    const Sim3d k = placed(n) * Sim3d(1.0, kf.rotation, kf.translation);
    (root == rq ? side_q : side_c).push_back({n, k.translation, k.rotation * Eigen::Vector3d::UnitZ()});
  }
  // Pairs that see the same place, the closest first (cost: distance and
  // angle, each relative to its limit).
  std::vector<std::tuple<double, int, int>> pairs;
  for (const Camera& a : side_q)
    for (const Camera& b : side_c) {
      const double dist = (a.centre - b.centre).norm(), cosine = a.axis.dot(b.axis);
      if (dist >= radius || cosine <= cos_max || tried_pairs_.count({std::min(a.node, b.node), std::max(a.node, b.node)}))
        continue;
      pairs.emplace_back(dist / radius + (1 - cosine) / (1 - cos_max), a.node, b.node);
    }
  std::sort(pairs.begin(), pairs.end());
  bool changed = false;
  int tried = 0;
  for (const auto& [cost, a, b] : pairs) {
    if (tried >= options_.loop_proposals || linker_.SameComponent(qn, cn)) break;
    // The newer submap queries, as with retrieval.
    const int query = std::max(a, b), candidate = std::min(a, b);
    DetectedLoop d;
    d.query_agent = nodes_[query].agent;
    d.query_submap = nodes_[query].submap;
    d.candidate_agent = nodes_[candidate].agent;
    d.candidate_submap = nodes_[candidate].submap;
    LoopEnds e;
    if (!FindLoopEnds(d, &e)) continue;
    ++tried;
    report_.proposals_tried++;
    report_.candidates++;
    if (options_.proposal_prior_radius > 0) {
      // Near where the hypothesis puts the candidate's submap in the query's.
      const Sim3d prior = placed(query).Inverse() * placed(candidate);
      d.verification = VerifyLoopNear(*e.query_keyframe->features, *e.candidate_keyframe->features, prior,
                                      options_.proposal_prior_radius, options_.loop.verification);
    } else {
      d.verification = VerifyLoop(*e.query_keyframe->features, *e.candidate_keyframe->features, options_.loop.verification);
    }
    if (d.verification.verified) report_.proposals_verified++;
    if (HandleCandidate(d, record)) changed = true;
  }
  return changed;
}

void MapServer::Process(SubmapMessage message) {
  AgentMap& map = maps_.at(message.agent);  // registered: Submit checked it
  const int local = message.submap.id;
  MAGIST3R_CHECK(local == map.NumSubmaps(), "agent ", message.agent, " sent submap ", local, " after ",
                 map.NumSubmaps(), " (Submit orders them)");
  const bool metric = message.submap.metric_scale;
  DescriptorVector descriptor = std::move(message.descriptor);
  std::shared_ptr<const KeyframeFeatures> features = std::move(message.features);

  // 1. Node and intra-agent edge.
  Sim3d world_from_node;
  int prev_node = -1;
  if (message.has_edge_to_previous) {
    prev_node = node_of_.at({message.agent, message.edge_to_previous.target});
    world_from_node = graph_.WorldFromNode(prev_node) * message.edge_to_previous.target_from_source;
  }
  const bool is_world = world_node_ < 0 && message.agent == world_agent_ && local == 0;
  const int node = graph_.AddNode(world_from_node, is_world, metric);
  if (is_world) {
    world_node_ = node;
    linker_.SetWorldNode(node);
  }
  nodes_.push_back({message.agent, local});
  changed_nodes_.push_back(node);
  linker_.AddNode(node, prev_node);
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
  }
  report_.submaps++;

  // 2.-4. Loops.
  Timer t;
  std::vector<DetectedLoop> detected =
      features ? detector_->Process(message.agent, local, std::move(descriptor), std::move(features))
               : detector_->Process(map.submap(local));
  report_.detection_seconds += t.Seconds();
  bool new_loop = false;
  int cloud_tries = 0;
  std::vector<int> candidate_records;
  for (DetectedLoop& d : detected) {
    report_.candidates++;
    const bool inter = d.query_agent != d.candidate_agent;
    if (!d.verification.verified && inter && cloud_aligner_ && cloud_tries < options_.cloud_max_per_query) {
      cloud_tries++;
      VerifyOnClouds(&d);
    }
    const int record = static_cast<int>(report_.loops.size());
    if (HandleCandidate(d, /*proposed_by=*/-1)) new_loop = true;
    candidate_records.push_back(record);
  }
  // Geometry proposes more pairs for the loops that wait for a second one.
  if (options_.loop_proposals > 0)
    for (int record : candidate_records)
      if (ProposeLoops(record)) new_loop = true;
  const LoopMergerStats ms = merger_->stats();
  report_.joint_windows = ms.joint_windows;
  report_.joint_seconds = ms.joint_seconds;
  report_.joint_fallbacks = ms.joint_fallbacks;
  report_.magma_merges = ms.magma_merges;
  report_.magma_seconds = ms.magma_seconds;

  // Links held back for evidence, once their sides have grown.
  if (RetryDeferredLinks(/*final=*/false)) new_loop = true;
  if (options_.revalidate_links_every > 0) RevalidateLinks();

  // 5. Optimise.
  since_optimization_++;
  if (options_.optimize && graph_.NumEdges() > 0 &&
      ((new_loop && since_optimization_ >= options_.loop_optimize_interval) ||
       (options_.optimize_every > 0 && since_optimization_ >= options_.optimize_every)))
    Optimize();
  else
    for (int n = 0; n < graph_.NumNodes(); ++n)
      maps_.at(nodes_[n].agent).SetWorldFromSubmap(nodes_[n].submap, graph_.WorldFromNode(n));
  Publish();
}

void MapServer::Optimize(bool final) {
  Timer t;
  if (final) {
    PoseGraphOptions o = options_.pose_graph;
    o.calibration_report = true;
    if (options_.calibrate_information) {
      const InformationCalibration c = CalibrateInformation(o, &graph_);
      report_.information_factors = c.factors;
      report_.calibration_rounds = c.rounds;
      report_.last_optimization = c.last;
    } else {
      report_.last_optimization = OptimizePoseGraph(o, &graph_);
    }
  } else if (options_.local_optimization_nodes > 0 && graph_.NumNodes() > options_.local_optimization_nodes) {
    // Newest first, so loop ends come before the submaps they close on: the
    // window grows from them.
    const std::vector<int> seeds(changed_nodes_.rbegin(), changed_nodes_.rend());
    PoseGraphOptions o = options_.pose_graph;
    o.max_iterations = std::min(o.max_iterations, options_.local_optimization_iterations);
    report_.last_optimization =
        OptimizePoseGraphLocally(o, &graph_, seeds, options_.local_optimization_nodes).summary;
    report_.local_optimizations++;
  } else {
    report_.last_optimization = OptimizePoseGraph(options_.pose_graph, &graph_);
  }
  changed_nodes_.clear();
  report_.optimizations++;
  report_.optimization_seconds += t.Seconds();
  report_.optimization_log.push_back({graph_.NumNodes(), graph_.NumEdges(), t.Seconds()});
  since_optimization_ = 0;
  for (int n = 0; n < graph_.NumNodes(); ++n)
    maps_.at(nodes_[n].agent).SetWorldFromSubmap(nodes_[n].submap, graph_.WorldFromNode(n));
}

void MapServer::UpdateComponents() {
  std::map<int, int> index_of_root;
  std::vector<int> roots;
  // Component 0 holds the world node; the others follow in node order.
  if (world_node_ >= 0) {
    index_of_root[linker_.Find(world_node_)] = 0;
    roots.push_back(linker_.Find(world_node_));
  }
  for (int n = 0; n < graph_.NumNodes(); ++n) {
    const int r = linker_.Find(n);
    if (!index_of_root.count(r)) {
      index_of_root[r] = static_cast<int>(roots.size());
      roots.push_back(r);
    }
  }
  component_of_node_.assign(graph_.NumNodes(), 0);
  report_.components.assign(roots.size(), {});
  std::vector<std::set<std::string>> seen(roots.size());
  for (int n = 0; n < graph_.NumNodes(); ++n) {
    const int c = index_of_root[linker_.Find(n)];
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
  for (std::size_t a = 0; a < server_agents_.size(); ++a) {
    PointCloud c = agent_map(server_agents_[a]).CloudOf(SubmapsIn(server_agents_[a], 0), 0);
    c.SetLabel(static_cast<std::uint16_t>(a));
    all.Append(c);
  }
  if (voxel > 0 && !all.empty()) return VoxelDownsample(all, voxel);
  return all;
}

}  // namespace magist3r
