// Components of the map server's pose graph and how they are linked.
//
// Every agent starts in a component of its own; the world is the component of
// the first registered agent's first submap. A verified inter-agent loop
// proposes where one component lies in the other. The linker decides which
// loops enter the graph by pairwise consistency maximisation (PCM, Mangelson
// et al., ICRA 2018): two loops between the same two components (before a
// link) or the same two agents (after it) are consistent when they put the
// one side at the same place in the other, that is when the cycle
// loop1, the first side's own poses, loop2^-1, the second side's own poses
// closes within the tolerances below. The largest set of mutually consistent
// loops (a maximum clique of that graph) wins:
//  - two components are linked (the one without the world moves rigidly,
//    Sim(3), onto the other) once a maximum clique of at least min_link_loops
//    loops holds the new loop and the link validator accepts the link;
//  - in an already linked component a new loop enters the graph when it
//    belongs to a maximum clique of the loops between its two agents and
//    that clique has min_link_loops loops or the loop agrees with the
//    current map; a loop that a larger clique contradicts is rejected, so a
//    look-alike place never pulls two linked agents apart.
// Loops that are neither wait (pending) and are reconsidered with every new
// loop of their pair.
//
// Competing hypotheses (look-alike places: two cliques of loops that each
// agree with themselves and put one side at two different places), with
// ComponentLinkerOptions::undo_ambiguous_links and ambiguity_ratio (off by
// default):
//  - a link is provisional while no third side has joined: when loops
//    between two agents of its two sides that contradict it form a clique
//    as large as the loops of those agents in the graph and as the edges
//    between the two sides (and of at least min_link_loops),
//    the link is undone: its loops leave the graph, the moved side leaves the
//    world (where the link had put it) and every loop of the two sides waits
//    again (kUnlinked). Loops PCM rejected in a linked component are kept as
//    evidence for this (they never enter the graph unless the link is undone);
//  - while two sides have two competing cliques of at least min_link_loops
//    loops, they link only when the larger is ambiguity_ratio times the other.
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "magist3r/backend/pose_graph.h"
#include "magist3r/geometry/sim3d.h"

namespace magist3r {

struct ComponentLinkerOptions {
  // Loops a link needs (a single spurious loop never merges maps).
  int min_link_loops = 2;
  // Pairwise consistency: rotation within max_rotation_deg, scale within
  // max_scale_ratio (|log|), the other side's submap origins within
  // max_translation_relative of the loops' reference depth (the query
  // submap's median depth in world units). 7.5 degrees since 2026-12-25
  // (5 before): two true loops between the same components disagree by
  // 3-8 degrees under the vggt-like source, so the first pair often stayed
  // two cliques of one. On the tuning split's full-tier apartment, coverage
  // 74.3 -> 80.9 % on scene seeds 6-10 and 93.0 -> 91.8 % on 1-5, joint
  // ATE 13.70 -> 13.32 and 16.52 -> 15.99 cm; the look-alike scenes link as
  // before (docs/benchmarks.md, "PCM at 7.5 degrees").
  double max_rotation_deg = 7.5;
  double max_scale_ratio = 0.1;
  double max_translation_relative = 0.3;
  // PCM looks at most at this many of the newest loops of a pair (the
  // maximum clique is exponential in the worst case).
  int max_loops_per_pair = 48;
  // A link on a single loop (fewer than min_link_loops): allowed when the
  // link validator compared at least this many submaps on each side and
  // accepted; with fewer the loop waits for a second one or for the sides
  // to grow (RetryDeferred). 0: never. Early in
  // the walks a look-alike loop passes a free-space check that has few views
  // to contradict it (docs/benchmarks.md, "Single-loop links").
  int single_loop_min_views = 0;
  // A link (on min_link_loops or more) whose loops include one verified on
  // views other than the keyframes (InterAgentLoop::from_other_views): only
  // when the free-space check compared at least this many submaps on each
  // side; with fewer the loops wait, and the link is proposed again with the
  // next loop between the two components or once the sides have grown
  // (RetryDeferred). Links on keyframe loops alone
  // are not held back. 0: link on the first check. The loops of several
  // views per submap let look-alike places form a clique early in the walks,
  // before either side has the views that contradict it (docs/benchmarks.md,
  // "Several views per submap").
  int link_min_views = 0;
  // Links re-checked as their sides grow (the map server's
  // revalidate_links_every): a link made on few views can be refuted later.
  // Competing cliques (see the header): undo a provisional link that as many
  // contradicting loops dispute, and link two sides with competing cliques
  // only when the larger holds ambiguity_ratio times the loops of the other.
  // Off by default: in a true meeting scene whose agents drift, true loops
  // formed competing cliques, the rule undid the true link and the ratio kept
  // the sides apart (docs/benchmarks.md, "Undoing ambiguous links").
  bool undo_ambiguous_links = false;
  double ambiguity_ratio = 1.0;
  // Inside a linked component PCM compares a loop with the other loops
  // between the same two agents only. A pair of consistent loops from two
  // neighbouring submaps onto a look-alike place outvotes a pair's one true
  // loop there, though loops of those submaps' agent with every other agent
  // hold it where it is; one such loop bent an 8-agent office by metres
  // (docs/benchmarks.md, "Loops that bend a linked map"). With this on, a
  // loop that does not agree with the map (AgreesWithMap) also faces, for
  // each of its two agents, the loops of that agent with any agent (in the
  // graph or waiting), compared by where they put that agent's submaps: it
  // waits while at least min_link_loops of them agree with each other and
  // outnumber those that agree with it (counting it), so that a look-alike
  // pair stays out and true loops that correct drift enter once they are
  // the larger set.
  bool pcm_agent_wide = false;
  // PCM inside a linked component: the tolerances of two loops (rotation,
  // scale, translation) grow by this share per submap between their ends on
  // the agent they are compared on, as the drift between them does (PCM's
  // odometry covariance). 0: fixed tolerances; then the first loops of a
  // linked pair fix the map's shape, and true loops farther along a drifting
  // walk are rejected as inconsistent with them.
  double pcm_drift = 0.0;
  // A link the free-space check refused: with 0 its clique's loops are
  // rejected for good. With K > 0 they wait instead, and the link is
  // proposed again (RetryDeferred: PCM and the free-space check at the poses
  // of then) once its two sides together hold K submaps more than at the
  // refusal (and again after each further K while refused). A true
  // link is refused when one side is bent where the other looks at it (a
  // drifting walk, a loop that bent a linked map); the side's own later
  // loops can reshape it. Each retry is one more free-space check; a false
  // link faces the views its sides gained meanwhile.
  int refused_retry_submaps = 0;
  // The free-space check of a link between two components, and the link,
  // use the Sim(3) that fits every loop of its clique (CliqueHypothesis)
  // instead of the newest loop's alone. Loops of one clique agree only
  // within the PCM tolerances (7.5 degrees, 10 % scale): the newest one can be
  // the least accurate, and a few degrees at room depth put the other side's
  // far walls in front of this side's views. On the tuning split's full-tier
  // apartment (scene seeds 1-5, sources 1-3) coverage 85.1 -> 90.1 %, two
  // runs gaining an agent and none losing one; the office, the quick tier
  // and the look-alike scenes unchanged (docs/benchmarks.md, "Links checked
  // where their whole clique puts them"). false: the newest loop's.
  bool clique_consensus = true;

  void Check() const;
};

struct InterAgentLoop {
  // target = the query submap's node, source = the candidate's; the edge's
  // target_from_source is the loop's query_from_candidate.
  PoseGraphEdge edge;
  int target_agent = 0, source_agent = 0;  // the caller's agent indices
  double reference_depth = 1;  // the query submap's median depth (its units)
  int id = -1;                 // the caller's id (e.g. the loop record)
  // Verified on views other than the two keyframes (OrbOptions::views): see
  // ComponentLinkerOptions::link_min_views.
  bool from_other_views = false;
};

enum class LinkOutcome {
  kAdded,    // entered the graph inside an already linked component
  kLinked,   // linked two components (and entered the graph)
  kPending,  // waits for loops that agree with it
  kRejected, // a larger set of consistent loops contradicts it
  kRefused,  // the link validator refused the link it proposed
  kUnlinked, // it and the loops it agrees with dispute a link as strongly as its loops hold it: undone
};
const char* LinkOutcomeName(LinkOutcome outcome);

struct LinkCheck {
  bool ok = true;
  double violation = -1;  // -1: not measured
  std::string failure;
  double worst_view_violation = -1;  // the largest share of one view (-1: not measured)
  // The evidence: submaps of each side that took part (-1: not measured).
  int views_fixed = -1, views_moved = -1;
  // The larger side's own violation (LinkValidatorOptions::self_margin; -1: not measured).
  double self_violation = -1;
};

struct LinkDecision {
  LinkOutcome outcome = LinkOutcome::kPending;
  int clique = 0;       // size of the largest consistent set holding the loop
  int contradicted = 0; // size of the largest consistent set without it
  LinkCheck check;      // kLinked / kRefused: the validator's answer
  std::string reason;
  // RetryDeferred: the link was refused before and is proposed again
  // (refused_retry_submaps), not held back for evidence.
  bool after_refusal = false;
  // Ids of the loops that entered the graph with this decision (the new one
  // and pending loops of its clique).
  std::vector<int> entered;
  // kUnlinked: the edges taken out of the graph (the link's loops and any
  // other edge between its two sides), and the ids of the linker's loops
  // that wait again (those that were in the graph or outvoted).
  std::vector<PoseGraphEdge> removed;
  std::vector<int> left;
};

// A link that can still be undone (no third side joined its component): the
// current nodes of its two sides and the loop that made it.
struct ProvisionalLink {
  int index = -1;                  // for UndoRefutedLink
  int fixed_node = -1, moved_node = -1;  // the linking loop's ends
  int loops = 0;                         // consistent loops that made it
  std::vector<int> fixed_nodes, moved_nodes;
};

class ComponentLinker {
 public:
  // Asked before two components are linked: would moving component
  // `moved_root` by T (into `fixed_root`'s frame) contradict what the other
  // side saw? `fixed_node`/`moved_node`: the loop's ends (to pick views near
  // the loop).
  using Validator = std::function<LinkCheck(int fixed_root, int moved_root, const Sim3d& T,
                                            int fixed_node, int moved_node)>;

  // `graph` is the server's; the linker adds loop edges and moves linked
  // components in it.
  ComponentLinker(const ComponentLinkerOptions& options, PoseGraph* graph);

  // A new node (already in the graph): a component of its own, or joined to
  // `previous` (an intra-agent edge; nothing moves).
  void AddNode(int node, int previous = -1);
  void SetWorldNode(int node) { world_node_ = node; }
  int Find(int node) const;
  bool SameComponent(int a, int b) const { return Find(a) == Find(b); }

  // Decides about a verified, merged inter-agent loop (see the header).
  LinkDecision AddLoop(const InterAgentLoop& loop, const Validator& validate);

  // Links held back for evidence (single_loop_min_views, link_min_views:
  // the free-space check had too few submaps on a side) are proposed again
  // once both sides have grown past the submaps that check compared, and,
  // with `final` (the end of the run: no more views will come), on the views
  // there are, without the minimum. Without this a deferred link waited for
  // a new loop between the same two components, which a short visit never
  // gives. Links the free-space check refused (refused_retry_submaps) are
  // proposed again once their two sides together hold that many submaps more
  // than at the refusal, `final` or not (LinkDecision::after_refusal).
  // Returns each retried loop's id (InterAgentLoop::id) with its new
  // decision.
  std::vector<std::pair<int, LinkDecision>> RetryDeferred(const Validator& validate, bool final);
  // Loops whose link is held back for evidence, or waits after a refusal
  // (see RetryDeferred).
  int NumDeferred() const;

  // Pairwise consistency of two loops under the graph's current poses.
  bool Consistent(const InterAgentLoop& a, const InterAgentLoop& b) const;
  // Inside one component: do a and b (both with an end on `agent`) put that
  // agent's submaps at the same place (pcm_agent_wide)?
  bool ConsistentOn(const InterAgentLoop& a, const InterAgentLoop& b, int agent) const;
  // Whether the loop agrees with the current map (its two ends already in
  // one component).
  bool AgreesWithMap(const InterAgentLoop& loop) const;

  // Links not undone whose component no third side has joined.
  std::vector<ProvisionalLink> ProvisionalLinks() const;
  // The free-space check refused a provisional link on its sides' later
  // views: every edge between the sides leaves the graph (d.removed), the
  // moved side leaves the world, and the linker's loops between the sides
  // are rejected for good (d.left), so the same clique does not link again.
  LinkDecision UndoRefutedLink(int index);

  int NumPending() const;
  int NumUndoneLinks() const { return undone_links_; }

 private:
  // kOutvoted: PCM rejected it in a linked component; it never enters the
  // graph but counts as evidence against the link (see the header).
  // kRefused: in the clique of a link the free-space check refused; it waits
  // for the retry of that link (refused_retry_submaps) and takes no part in
  // PCM until then.
  enum class Status { kPending, kInGraph, kRejected, kOutvoted, kRefused };
  struct Stored {
    InterAgentLoop loop;
    Status status = Status::kPending;
    // Its link was held back for evidence: the submaps a side the free-space
    // check compared then (-1: not held back).
    int deferred_views = -1;
    // The loop whose link was refused: the submaps of its two sides
    // (components) then (-1: none). Its clique's other loops name it in
    // refused_by.
    int refused_size = -1;
    int refused_by = -1;
  };
  // Decides about loops_[index] (AddLoop, RetryDeferred).
  LinkDecision Decide(int index, const Validator& validate, bool final);
  // pcm_agent_wide: the largest clique of loops (in the graph or waiting)
  // with an end on `agent`, inside loops_[index]'s component, that disagrees
  // with it, and the largest that agrees with it (counting it).
  std::pair<int, int> AgentWideCliques(int index, int agent) const;
  // Do two corrections (world-frame Sim(3)s) agree: rotation, scale, and
  // where they put points pa and pb, within the tolerances times `widen`
  // (translation relative to `reference`)?
  bool SameCorrection(const Sim3d& ha, const Sim3d& hb, const Eigen::Vector3d& pa, const Eigen::Vector3d& pb,
                      double reference, double widen) const;
  // Submaps between two nodes of one segment (0: different segments).
  int StepsApart(int a, int b) const {
    return segment_start_[a] == segment_start_[b] ? std::abs(segment_step_[a] - segment_step_[b]) : 0;
  }
  // Nodes per component, by root node (0 for nodes that are no root).
  std::vector<int> ComponentSizes() const;
  // A link, by the first nodes of the agent segments on each side when it
  // was made (a later submap belongs to the side of its segment).
  struct LinkRecord {
    std::vector<bool> fixed_side, moved_side;  // by segment start node
    int fixed_node = -1, moved_node = -1;      // the linking loop's ends
    int loops = 0;                             // the clique that made it
    bool undone = false;
  };
  // Whether a node outside the link's two sides is in their component.
  bool ThirdSideJoined(const LinkRecord& l) const;
  // Takes the link out (edges between its sides, the components anew); the
  // linker's loops between the sides that were in the graph or outvoted
  // (every one of them when `all`) get `status`; fills d.removed and d.left.
  void RemoveLink(LinkRecord* l, Status status, bool all, LinkDecision* d);
  // Undoes the newest link that separates the loop's ends, if no third side
  // joined since and `clique` is at least the number of graph edges between
  // its sides (*holding); fills d.removed and d.left. False otherwise.
  bool Unlink(const InterAgentLoop& loop, int clique, LinkDecision* d, int* holding);
  bool OnSide(const std::vector<bool>& side, int node) const {
    const int s = segment_start_[node];
    return s < static_cast<int>(side.size()) && side[s];
  }
  // Where the loop puts its source side in its target side's frame.
  Sim3d Hypothesis(const PoseGraphEdge& e) const;
  // The Sim(3) moving the other component onto target_root's that best fits
  // the loops of `clique` (bits over `set`, indices into loops_).
  Sim3d CliqueHypothesis(const std::vector<int>& set, std::uint64_t clique, int target_root) const;
  double ReferenceLength(const InterAgentLoop& loop) const;
  void Link(int target_node, int source_node, const Sim3d& target_from_source);

  ComponentLinkerOptions options_;
  PoseGraph* graph_;
  mutable std::vector<int> parent_;
  std::vector<int> segment_start_;  // per node: the first node of its segment
  std::vector<int> segment_step_;   // per node: its index in its segment
  int world_node_ = -1;
  std::vector<Stored> loops_;
  std::vector<LinkRecord> links_;
  int undone_links_ = 0;
};

// The largest clique of an undirected graph given by its adjacency rows
// (bit j of adjacency[i]: i and j are adjacent; at most 64 vertices) among
// the vertices in `allowed` (bitmask); ties go to the clique found first
// (smallest vertex indices). Bron-Kerbosch with pivoting.
std::uint64_t MaximumClique(const std::vector<std::uint64_t>& adjacency, std::uint64_t allowed);

}  // namespace magist3r
