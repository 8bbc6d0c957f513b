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

#include <condition_variable>
#include <deque>
#include <map>
#include <memory>
#include <mutex>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include "magist3r/alignment/submap_aligner.h"
#include "magist3r/backend/pose_graph.h"
#include "magist3r/backend/pose_graph_optimizer.h"
#include "magist3r/loop/loop_detector.h"
#include "magist3r/map/agent_map.h"
#include "magist3r/map/messages.h"

namespace magist3r {

// Loop detection as the server uses it: verification needs 15 RANSAC inliers
// (not loop/'s 25) because a link between two agents also needs
// min_link_loops agreeing loops; measured on generated scenes this doubles
// inter-agent recall while the agreement keeps false links out.
LoopDetectorOptions DefaultServerLoopOptions();

struct MapServerOptions {
  LoopDetectorOptions loop = DefaultServerLoopOptions();
  PoseGraphOptions pose_graph;
  // Optimise the pose graph at all (--no-pgo turns it off; loops still link
  // agents).
  bool optimize = true;
  // Optimise after this many new submaps without a new loop (0: only after
  // loops and at the end).
  int optimize_every = 20;
  // How a verified loop's Sim(3) is estimated: "points", "ricp" or "joint".
  std::string merge = "points";
  AlignerOptions aligner;
  // joint: frames per side in the joint window (the keyframe and the nearest
  // frames of its submap; only the keyframes are aligned, the others give
  // the network context).
  int joint_frames_per_side = 2;
  // joint: refuse an estimate that disagrees with the verified feature
  // matches (by the link_max_* tolerances below). A network given two
  // places that only look alike still returns a pose; so does the simulated
  // source, from ground truth, which no network could.
  bool joint_check_features = true;
  // Detect loops inside one agent too (not only between agents).
  bool intra_agent_loops = true;
  // Two components (e.g. two agents) are linked only once this many verified
  // loops between them agree on where one lies in the other (a single
  // spurious loop never merges maps); agreement: rotation within
  // link_max_rotation_deg, scale within link_max_scale_ratio, position within
  // link_max_translation_relative of the query's median depth.
  int min_link_loops = 2;
  double link_max_rotation_deg = 5.0;
  double link_max_scale_ratio = 0.1;
  double link_max_translation_relative = 0.3;
  // Free-space check before two components are linked: the points of each,
  // moved by the proposed link, are projected into the other's keyframes; a
  // point clearly in front of what a keyframe saw (by more than
  // free_space_tolerance of the depth) contradicts the link. Look-alike
  // places pass single-view verification but their surroundings contradict
  // each other. A link is refused when more than max_free_space_violation
  // of the comparable points contradict it.
  double free_space_tolerance = 0.1;
  double max_free_space_violation = 0.15;

  void Check() const;
};

struct LoopRecord {
  std::string query_agent, candidate_agent;
  int query_submap = 0, candidate_submap = 0;
  double score = 0;
  bool verified = false;
  bool accepted = false;  // verified and the merge estimate succeeded
  bool linked_components = false;
  bool pending = false;  // waits for a second loop that agrees before linking
  double free_space_violation = -1;  // of the proposed link (-1: not checked)
  std::string failure;
  Sim3d query_from_candidate;
  int inliers = 0;
};

struct MapServerReport {
  int submaps = 0;
  int candidates = 0;
  int verified = 0;
  int accepted_intra = 0;
  int accepted_inter = 0;
  int refused_links = 0;  // proposed links that failed the free-space check
  int joint_windows = 0;  // joint predictions requested (merge "joint")
  double joint_seconds = 0;  // of which in the point-map source
  int optimizations = 0;
  double detection_seconds = 0;
  double merge_seconds = 0;
  double optimization_seconds = 0;
  std::vector<LoopRecord> loops;
  PoseGraphSummary last_optimization;
  // Components of the final graph: for each, the agents it holds; component 0
  // holds the world node.
  std::vector<std::vector<std::string>> components;
  std::string Summary() const;
};

class MapServer {
 public:
  // `descriptor`: shared global descriptor (null: created from options.loop).
  // `joint`: answers joint-window requests; required for merge "joint".
  explicit MapServer(const MapServerOptions& options,
                     std::shared_ptr<const GlobalDescriptor> descriptor = nullptr,
                     JointPredictor joint = nullptr);
  ~MapServer();
  MapServer(const MapServer&) = delete;
  MapServer& operator=(const MapServer&) = delete;

  // Agents in the order of registration; the first one defines the world.
  void RegisterAgent(const std::string& agent);
  // Thread-safe; never blocks on processing.
  void Submit(SubmapMessage message);
  // The agent will send no more submaps (thread-safe).
  void FinishAgent(const std::string& agent);
  // Processes what is queued, runs the final optimisation and stops the
  // server thread. Rethrows an error the server thread met.
  void Finish();

  // After Finish():
  const MapServerReport& report() const { return report_; }
  const std::vector<std::string>& agents() const { return agent_order_; }
  const AgentMap& agent_map(const std::string& agent) const;
  // The component index (into report().components) of an agent's submap.
  int ComponentOf(const std::string& agent, int submap) const;
  // Whether the agent has submaps in the world component (component 0).
  bool InWorld(const std::string& agent) const;
  // Submaps of `agent` in component `component`.
  std::vector<int> SubmapsIn(const std::string& agent, int component) const;
  // Points of every submap in component 0 (the world), in the world frame.
  PointCloud WorldCloud(double voxel) const;

 private:
  struct NodeRef {
    std::string agent;
    int submap = 0;
  };
  void Loop();
  void Process(SubmapMessage message);
  int Find(int node);
  void Link(int target_node, int source_node, const Sim3d& target_from_source);
  // A verified loop between two components: links them once enough loops
  // agree. Returns true when it linked them now.
  bool ProposeLink(const PoseGraphEdge& edge, double reference_depth, LoopRecord* record);
  // Fraction of comparable points that contradict moving component `moved`
  // by T onto component `fixed` (see free_space_tolerance).
  double FreeSpaceViolation(int fixed_root, int moved_root, const Sim3d& T);
  // The `joint` estimate of query_from_candidate for a verified loop.
  SubmapAlignment JointAlign(const Submap& query, const Submap& candidate,
                             const Sim3d& feature_estimate);
  void Optimize();
  void UpdateComponents();

  MapServerOptions options_;
  std::unique_ptr<LoopDetector> detector_;
  std::unique_ptr<SubmapAligner> ricp_;
  std::unique_ptr<SubmapAligner> overlap_;  // joint: each side to the joint prediction
  JointPredictor joint_;
  std::vector<std::string> agent_order_;
  std::map<std::string, AgentMap> maps_;
  std::map<std::pair<std::string, int>, int> node_of_;
  std::vector<NodeRef> nodes_;
  std::vector<int> parent_;  // union-find over nodes
  PoseGraph graph_;
  int world_node_ = -1;
  int since_optimization_ = 0;
  MapServerReport report_;
  std::vector<int> component_of_node_;
  struct PendingLink {
    PoseGraphEdge edge;
    double reference_depth = 1;
  };
  std::vector<PendingLink> pending_;

  std::mutex mutex_;
  std::condition_variable cv_;
  // Messages wait per agent and are processed in a fixed order: always the
  // next submap of the agent with the fewest processed submaps (ties by
  // registration). So a run gives the same result whatever the threads'
  // timing. An agent that is done (FinishAgent) no longer holds others up.
  std::map<std::string, std::deque<SubmapMessage>> inbox_;
  std::map<std::string, int> processed_;
  std::set<std::string> done_agents_;
  bool finishing_ = false;
  std::exception_ptr error_;
  std::thread thread_;
};

}  // namespace magist3r
