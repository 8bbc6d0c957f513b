// The map server (stages 2 and 3 of docs/design.md). Agents submit submaps
// as messages (Submit is thread-safe and returns at once); one server thread
// owns the global pose graph and map and, per submap:
//  1. adds a node (world_from_submap, Sim(3); SE(3) for metric submaps) and
//     the intra-agent merge edge to the agent's previous submap;
//  2. detects loops: keyframe retrieval across all agents, geometric
//     verification (loop/), intra- and inter-agent;
//  3. estimates each verified loop's Sim(3) with the inter-agent merge
//     strategy ("points": the verified 3D-3D feature matches, RANSAC + IRLS;
//     "ricp": FPFH RANSAC + ICP on the two submaps' clouds; "joint": the
//     point-map source run once more on frames of both submaps, each side
//     aligned to that joint prediction through its keyframe) and adds an edge;
//  4. links components: before an agent has a verified link to the world
//     (the first registered agent's first submap), it lives in a frame of its
//     own; when a loop joins two components, the one without the world moves
//     rigidly (Sim(3)) onto the other so the loop holds;
//  5. optimises the pose graph (Levenberg-Marquardt, robust loss) after each
//     new loop and every `optimize_every` submaps, and once more at Finish.
// Components that never meet stay apart and are reported as such.
#pragma once

#include <map>
#include <memory>
#include <mutex>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include "magist3r/alignment/ricp_aligner.h"
#include "magist3r/alignment/submap_aligner.h"
#include "magist3r/backend/pose_graph.h"
#include "magist3r/backend/pose_graph_optimizer.h"
#include "magist3r/loop/loop_detector.h"
#include "magist3r/map/agent_map.h"
#include "magist3r/map/component_linker.h"
#include "magist3r/map/link_validator.h"
#include "magist3r/map/loop_merger.h"
#include "magist3r/map/messages.h"
#include "magist3r/map/submap_scheduler.h"

namespace magist3r {

// Loop detection as the server uses it: verification needs 15 RANSAC inliers
// (not loop/'s 25) because a link between two agents also needs
// min_link_loops agreeing loops; measured on generated scenes this doubles
// inter-agent recall while the agreement keeps false links out.
LoopDetectorOptions DefaultServerLoopOptions();
// Cloud verification's registration: FPFH at 10 % of the query's median
// depth with 2,000 RANSAC iterations, ICP refined down to 5 % (0.2-1.3 s a
// candidate on 2 cores, not the 6 s of the RICP merge's defaults;
// docs/benchmarks.md, "The apartment").
AlignerOptions DefaultCloudAlignerOptions();

struct MapServerOptions {
  LoopDetectorOptions loop = DefaultServerLoopOptions();
  PoseGraphOptions pose_graph;
  // Optimise the pose graph at all (--no-pgo turns it off; loops still link
  // agents).
  bool optimize = true;
  // Optimise after this many new submaps without a new loop (0: only after
  // loops and at the end).
  int optimize_every = 20;
  // After a new loop, optimise only when at least this many submaps were
  // served since the last optimisation (0: after every new loop). The whole
  // graph is solved each time, so at scale this bounds the back end's cost
  // (docs/benchmarks.md, "Map server at scale"); the final optimisation runs
  // regardless.
  int loop_optimize_interval = 0;
  // Once the graph has more nodes than this, the optimisations while the map
  // grows are local (backend's OptimizePoseGraphLocally): the nodes nearest
  // to what changed since the last one (new submaps, ends of new loops), at
  // most this many, with their other neighbours held; the final optimisation
  // solves the whole graph. 0: always the whole graph. Every scene of the
  // benchmark suite stays under the default, so its results are whole-graph
  // solves.
  int local_optimization_nodes = 200;
  // Levenberg-Marquardt iterations of a local solve at most (the final solve
  // keeps pose_graph.max_iterations): a window that moved a little converges
  // in a few, and the next solve or the final one goes on from there.
  int local_optimization_iterations = 20;
  // How a verified loop's Sim(3) is estimated (map/loop_merger.h).
  MergeStrategy merge = MergeStrategy::kPoints;
  LoopMergerOptions merger;
  // Which inter-agent loops enter the graph and when components are linked
  // (map/component_linker.h: PCM over the loops between two components or
  // two agents, min_link_loops agreeing loops per link).
  ComponentLinkerOptions linker;
  // The free-space check of a proposed link (map/link_validator.h).
  LinkValidatorOptions free_space;
  // At the end, estimate each edge type's variance factor and rescale its
  // informations until they fit (variance component estimation,
  // CalibrateInformation), then keep that solution. Off: the final
  // optimisation only reports the factors.
  bool calibrate_information = false;
  // Detect loops inside one agent too (not only between agents).
  bool intra_agent_loops = true;
  // Cloud verification: an inter-agent candidate whose feature verification
  // failed is registered again on the two submaps' clouds (FPFH RANSAC + ICP,
  // alignment/ricp_aligner.h with cloud_aligner) and verified if that
  // estimate passes the same dense check of the two keyframes. At wide
  // baselines and low resolution ORB keeps too few true matches; the point
  // maps still overlap. A loop found so still needs PCM and the free-space
  // check to link anything.
  bool cloud_verification = false;
  // At most this many of a query's failed inter-agent candidates (best
  // descriptor score first) are registered on the clouds.
  int cloud_max_per_query = 2;
  AlignerOptions cloud_aligner = DefaultCloudAlignerOptions();
  // ICP refinement of verified loops (option --loop-icp-refine): the feature
  // estimate of a verified loop (a few dozen 3D-3D matches at wide baselines)
  // is refined by ICP on the two submaps' clouds
  // (alignment/ricp_aligner.h, RefineAlignmentIcp) and replaced when the
  // refinement stays within icp_refine's gates and the refined estimate
  // passes the same dense check of the two keyframes; otherwise the feature
  // estimate stays. Loops found on the clouds are not refined again.
  bool loop_icp_refine = false;
  // Loops proposed by geometry (--loop-proposals K): a verified loop between
  // two components that waits for a second one (PCM: a link needs
  // min_link_loops) puts the one side into the other's frame. Pairs of
  // keyframes of the two sides that then see the same place (camera centres
  // within proposal_radius_relative of the loop's reference depth, viewing
  // directions within proposal_max_angle_deg), the closest first, are
  // verified and merged as if retrieval had proposed them, up to K for each
  // waiting loop and never a pair tried before. A true loop's hypothesis
  // finds the co-visible pairs that appearance retrieval ranked too low; the
  // loops they give must still pass verification, PCM and the free-space
  // check (a false hypothesis points at views that contradict it). 0: off.
  int loop_proposals = 0;
  double proposal_radius_relative = 0.5;
  double proposal_max_angle_deg = 30;
  // A proposed pair is verified from the matches near where the hypothesis
  // puts them (within this share of the query's median depth;
  // loop/loop_verification.h, VerifyLoopNear), then the model RANSAC finds
  // in them alone; 0: the ratio-test verification of retrieved candidates.
  double proposal_prior_radius = 0.3;
  // Links re-checked as they grow (option --revalidate-links N): a link
  // whose component no third side has joined is checked again by the
  // free-space check (the same limits, the views nearest its loop at the
  // current poses) whenever its two sides together have N more submaps than
  // at its last check; refused, it is undone (the sides part, the loops
  // between them are rejected; map/component_linker.h). A look-alike link
  // made early, when few views could contradict it, meets the views that
  // can later. 0: off. Only links made on fewer than revalidate_below_loops
  // consistent loops are re-checked: true links of drifting agents also
  // contradict more views as the sides grow (the tuning split's apartment
  // lost 2 true two-loop links so), and a single loop is what look-alike
  // places produce early (docs/benchmarks.md, "Re-checking links").
  int revalidate_links_every = 0;
  int revalidate_below_loops = 2;
  IcpRefineOptions icp_refine;
  // The inbox and the order submaps are served in (map/submap_scheduler.h:
  // a logical clock, a silent agent's wait bound, back-pressure, replay).
  SchedulerOptions scheduler;

  void Check() const;
};

struct LoopRecord {
  std::string query_agent, candidate_agent;
  int query_submap = 0, candidate_submap = 0;
  double score = 0;
  bool verified = false;
  bool accepted = false;  // verified and the merge estimate succeeded
  bool linked_components = false;
  bool pending = false;  // waits for loops that agree with it (PCM)
  bool rejected = false; // contradicted by a larger set of consistent loops (PCM)
  bool in_graph = false; // its edge is in the pose graph (possibly entered later)
  double free_space_violation = -1;  // of the proposed link (-1: not checked)
  double free_space_worst_view = -1;  // the largest share of one view (-1: not checked)
  double free_space_self_violation = -1;  // the larger side's own violation (-1: not measured or not needed)
  std::string failure;
  Sim3d query_from_candidate;
  int inliers = 0;
  // The views of the two submaps the estimate came from (0 0: the keyframes;
  // see OrbOptions::views).
  int query_view = 0, candidate_view = 0;
  bool cloud_verified = false;  // verified by cloud verification (see the options)
  // ICP refinement (loop_icp_refine): whether it replaced the feature
  // estimate, the rotation it changed (degrees; -1: not run), or why not.
  bool icp_refined = false;
  double icp_correction_deg = -1;
  std::string icp_failure;
  // Proposed by geometry (MapServerOptions::loop_proposals), not retrieval:
  // the index (in MapServerReport::loops) of the waiting loop whose
  // hypothesis proposed it; -1: retrieved.
  int proposed_by = -1;
  // Accepted on the `points` estimate because the joint one failed
  // (--joint-fallback-points): why it failed; "" otherwise.
  std::string merge_fallback;
};

struct MapServerReport {
  int submaps = 0;
  int candidates = 0;
  int verified = 0;
  int accepted_intra = 0;
  int accepted_inter = 0;
  int refused_links = 0;  // proposed links that failed the free-space check
  int undone_links = 0;   // links undone as ambiguous (component_linker.h)
  int revalidations = 0, refuted_links = 0;  // re-checks of links, and links they undid
  int local_optimizations = 0;  // of optimizations, local solves (see local_optimization_nodes)
  int cloud_tried = 0, cloud_verified = 0;  // cloud verification (see the options)
  double cloud_seconds = 0;
  int icp_tried = 0, icp_refined = 0;  // ICP refinement of verified loops
  int proposals_tried = 0, proposals_verified = 0;  // loops proposed by geometry (loop_proposals)
  double icp_seconds = 0;
  int rejected_loops = 0; // inter-agent loops PCM rejected
  // Links held back for evidence (the linker's single_loop_min_views,
  // link_min_views) proposed again as their sides grew or at the end, and
  // refused links proposed again (refused_retry_submaps), of which
  // refused_link_retries (ComponentLinker::RetryDeferred).
  int link_retries = 0;
  int refused_link_retries = 0;
  // What the agents sent (Submap::MemoryBytes of each accepted message: the
  // size a transport has to move, before any compression).
  std::int64_t bytes_received = 0;
  std::int64_t max_submap_bytes = 0;
  // The order the submaps were served in (the logical clock's log; replay
  // it with SchedulerOptions::replay) and how often back-pressure held an
  // agent's Submit.
  std::vector<ScheduleEntry> order;
  int blocked_submits = 0;
  int joint_windows = 0;  // joint predictions requested (merge "joint")
  double joint_seconds = 0;  // of which in the point-map source
  int joint_fallbacks = 0;   // loops accepted on the points estimate instead (joint_fallback_points)
  int magma_merges = 0;       // MAGMA registrations requested (merge "magma")
  double magma_seconds = 0;   // in the networks
  int optimizations = 0;
  // Server time of each served submap, in serving order (detection,
  // verification, merge, linking, any optimisation it triggered), and each
  // optimisation with the size of the graph it solved.
  std::vector<double> process_seconds;
  struct OptimizationRecord {
    int nodes = 0, edges = 0;
    double seconds = 0;
  };
  std::vector<OptimizationRecord> optimization_log;
  double detection_seconds = 0;
  double merge_seconds = 0;
  double optimization_seconds = 0;
  std::vector<LoopRecord> loops;
  PoseGraphSummary last_optimization;
  // With calibrate_information: per edge type, what its informations were
  // divided by (0: no edge of the type), and the rounds it took.
  std::array<double, kNumPoseGraphEdgeTypes> information_factors{};
  int calibration_rounds = 0;
  // Components of the final graph: for each, the agents it holds; component 0
  // holds the world node.
  std::vector<std::vector<std::string>> components;
  std::string Summary() const;
};

// An agent's submap poses as the server last published them (after each
// processed submap and each optimisation).
struct PublishedPoses {
  std::int64_t version = 0;  // grows with every publication (0: none yet)
  // The server's logical clock at publication: the poses reflect every
  // submap served up to this tick (-1: none).
  std::int64_t clock = -1;
  std::vector<Sim3d> world_from_submap;  // by agent-local submap id
  std::vector<bool> in_world;            // submap in the world component
};

class MapServer {
 public:
  // `descriptor`: shared global descriptor (null: created from options.loop).
  // `joint`: answers joint-window requests; required for merge "joint".
  // `magma`: answers MAGMA merge requests; required for merge "magma".
  explicit MapServer(const MapServerOptions& options,
                     std::shared_ptr<const GlobalDescriptor> descriptor = nullptr,
                     JointPredictor joint = nullptr, MagmaPredictor magma = nullptr);
  ~MapServer();
  MapServer(const MapServer&) = delete;
  MapServer& operator=(const MapServer&) = delete;

  // Agents in the order of registration; the first one defines the world.
  // Thread-safe; an agent may join at any time before Finish().
  void RegisterAgent(const std::string& agent);
  // Thread-safe. A message the server cannot take (unregistered or finished
  // agent, a submap id out of order or repeated, a malformed edge or pose)
  // is refused with magist3r::Error naming the field; nothing already
  // accepted is affected. Blocks only while the agent's inbox is full
  // (back-pressure: SchedulerOptions::inbox_capacity).
  void Submit(SubmapMessage message);
  // As Submit, but returns false at once (nothing taken) when the agent's
  // inbox is full: a network transport answers "busy, retry".
  bool TrySubmit(SubmapMessage& message);
  // What a message must hold and how to make it (thread-safe): the features
  // computed on the agent's side with the server's descriptor; the
  // keyframe's whole dense data only for the joint merge.
  MessageOptions MessageNeeds() const;
  // The agent will send no more submaps (thread-safe).
  void FinishAgent(const std::string& agent);
  // Processes what is queued, runs the final optimisation and stops the
  // server thread. Rethrows an error the server thread met.
  void Finish();

  // Thread-safe, at any time: the agent's poses as last published (empty
  // before its first submap was processed). Agents read them while running.
  PublishedPoses Poses(const std::string& agent) const;
  // Thread-safe, at any time: the loops verification accepted or refused so
  // far (LoopRecord::verified), as of the last publication.
  std::vector<LoopRecord> VerifiedLoops() const;

  // After Finish():
  const MapServerReport& report() const { return report_; }
  const std::vector<std::string>& agents() const { return server_agents_; }
  const AgentMap& agent_map(const std::string& agent) const;
  // The component index (into report().components) of an agent's submap.
  int ComponentOf(const std::string& agent, int submap) const;
  // Whether the agent has submaps in the world component (component 0).
  bool InWorld(const std::string& agent) const;
  // Submaps of `agent` in component `component`.
  std::vector<int> SubmapsIn(const std::string& agent, int component) const;
  // Points of every submap in component 0 (the world), in the world frame,
  // labelled with their agent's index in agents().
  PointCloud WorldCloud(double voxel) const;

 private:
  struct NodeRef {
    std::string agent;
    int submap = 0;
  };
  void Loop();
  // The checks of a message that need no server state (caller's thread).
  void CheckMessage(const SubmapMessage& message) const;
  void Process(SubmapMessage message);
  // Cloud verification of a failed candidate (see MapServerOptions): on
  // success d->verification is replaced, else its failure says why.
  // A loop's two keyframes (with features) and submaps; false when either
  // keyframe or its features are missing.
  struct LoopEnds {
    const KeyframeEntry* query_keyframe = nullptr;
    const KeyframeEntry* candidate_keyframe = nullptr;
    const Submap* query = nullptr;
    const Submap* candidate = nullptr;
  };
  bool FindLoopEnds(const DetectedLoop& d, LoopEnds* e) const;
  // A node's submap where the graph puts it, as the free-space check takes it.
  LinkView ViewOf(int node) const;
  // Edges a linker decision took out: their loop records leave the graph
  // (with `reason`) and their nodes count as changed.
  void TakeOutOfGraph(const std::vector<PoseGraphEdge>& removed, const std::string& reason);
  void VerifyOnClouds(DetectedLoop* d);
  // A candidate after verification: its record, and for a verified one the
  // merge, the edge and the linker. Returns whether the graph changed.
  bool HandleCandidate(DetectedLoop& d, int proposed_by);
  // loop_proposals: pairs that report_.loops[record]'s hypothesis puts at
  // the same place, verified (HandleCandidate). Returns whether the graph changed.
  bool ProposeLoops(int record);
  // loop_icp_refine: refines d's verified estimate on the clouds (see the options).
  void RefineOnClouds(DetectedLoop* d, LoopRecord* rec);
  // revalidate_links_every: re-checks the links that grew enough.
  void RevalidateLinks();
  // A verified, merged loop between two agents or two components: to the
  // linker (PCM, links).
  // Returns whether the graph changed (the loop entered it, or a link was undone).
  bool HandleLinkingLoop(const PoseGraphEdge& edge, double reference_depth, int record);
  // Records a linker decision about report_.loops[record] (graph edges, the
  // record's state, the log); true when loops entered the graph.
  bool ApplyLinkDecision(const LinkDecision& d, int record);
  // ComponentLinker::RetryDeferred with the free-space check; true when
  // loops entered the graph.
  bool RetryDeferredLinks(bool final);
  ComponentLinker::Validator LinkValidatorFn() const;
  LinkCheck ValidateLink(int fixed_root, int moved_root, const Sim3d& T, int fixed_node,
                         int moved_node) const;
  void Optimize(bool final = false);
  void UpdateComponents();
  void Publish();
  int AgentIndex(const std::string& agent) const;

  // Owned by the server thread (and read after Finish).
  MapServerOptions options_;
  std::unique_ptr<LoopDetector> detector_;
  std::unique_ptr<LoopMerger> merger_;
  // revalidate_links_every: the linker's link index -> submaps of its two
  // sides at its last check.
  std::map<int, int> link_checked_submaps_;
  std::unique_ptr<SubmapAligner> cloud_aligner_;  // null: cloud verification off
  // Nodes added or joined by a new loop edge since the last optimisation
  // (the seeds of a local solve).
  std::vector<int> changed_nodes_;
  LinkValidator validator_;
  std::map<std::string, AgentMap> maps_;
  std::vector<std::string> server_agents_;  // agents the server thread knows, in registration order
  std::string world_agent_;
  std::map<std::pair<std::string, int>, int> node_of_;
  // Pairs of nodes (smaller first) verification has been asked about
  // (kept with loop_proposals only).
  std::set<std::pair<int, int>> tried_pairs_;
  std::vector<NodeRef> nodes_;
  PoseGraph graph_;
  ComponentLinker linker_;
  int world_node_ = -1;
  int since_optimization_ = 0;
  MapServerReport report_;
  std::vector<int> component_of_node_;

  mutable std::mutex published_mutex_;
  std::map<std::string, PublishedPoses> published_;
  std::vector<LoopRecord> published_loops_;
  std::int64_t publications_ = 0;

  SubmapScheduler scheduler_;
  std::int64_t clock_ = -1;  // tick of the submap being / last processed
  std::exception_ptr error_;
  std::thread thread_;
};

}  // namespace magist3r
