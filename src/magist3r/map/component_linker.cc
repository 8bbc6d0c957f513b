#include "magist3r/map/component_linker.h"

#include <algorithm>
#include <bit>
#include <cmath>

#include "magist3r/geometry/rigid3d.h"
#include "magist3r/geometry/umeyama.h"
#include "magist3r/util/check.h"

namespace magist3r {

void ComponentLinkerOptions::Check() const {
  MAGIST3R_REQUIRE(min_link_loops >= 1, "--min-link-loops must be >= 1, got ", min_link_loops);
  MAGIST3R_REQUIRE(single_loop_min_views >= 0, "--single-loop-min-views must be >= 0, got ", single_loop_min_views);
  MAGIST3R_REQUIRE(link_min_views >= 0, "--link-min-views must be >= 0, got ", link_min_views);
  MAGIST3R_REQUIRE(pcm_drift >= 0, "--pcm-drift must be >= 0, got ", pcm_drift);
  MAGIST3R_REQUIRE(refused_retry_submaps >= 0, "--refused-link-retry must be >= 0, got ", refused_retry_submaps);
  MAGIST3R_REQUIRE(max_rotation_deg > 0, "--link-max-rotation must be > 0, got ",
                   max_rotation_deg);
  MAGIST3R_REQUIRE(max_scale_ratio > 0, "--link-max-scale must be > 0, got ",
                   max_scale_ratio);
  MAGIST3R_REQUIRE(max_translation_relative > 0,
                   "--link-max-translation must be > 0, got ", max_translation_relative);
  MAGIST3R_REQUIRE(max_loops_per_pair >= 2 && max_loops_per_pair <= 64,
                   "option pcm_max_loops_per_pair must be in [2, 64], got ", max_loops_per_pair);
  MAGIST3R_REQUIRE(ambiguity_ratio >= 1, "--link-ambiguity-ratio must be >= 1, got ", ambiguity_ratio);
}

const char* LinkOutcomeName(LinkOutcome outcome) {
  switch (outcome) {
    case LinkOutcome::kAdded: return "added";
    case LinkOutcome::kLinked: return "linked";
    case LinkOutcome::kPending: return "pending";
    case LinkOutcome::kRejected: return "rejected";
    case LinkOutcome::kRefused: return "refused";
    case LinkOutcome::kUnlinked: return "unlinked";
  }
  return "?";
}

namespace {

void BronKerbosch(std::uint64_t r, std::uint64_t p, std::uint64_t x,
                  const std::vector<std::uint64_t>& adj, std::uint64_t* best) {
  if (p == 0 && x == 0) {
    if (std::popcount(r) > std::popcount(*best)) *best = r;
    return;
  }
  if (std::popcount(r) + std::popcount(p) <= std::popcount(*best)) return;  // cannot beat it
  // Pivot: the vertex of p | x with most neighbours in p.
  int pivot = -1, most = -1;
  for (std::uint64_t px = p | x; px != 0; px &= px - 1) {
    const int u = std::countr_zero(px);
    const int n = std::popcount(p & adj[u]);
    if (n > most) {
      most = n;
      pivot = u;
    }
  }
  for (std::uint64_t c = p & ~adj[pivot]; c != 0; c &= c - 1) {
    const int v = std::countr_zero(c);
    const std::uint64_t bit = std::uint64_t{1} << v;
    BronKerbosch(r | bit, p & adj[v], x & adj[v], adj, best);
    p &= ~bit;
    x |= bit;
  }
}

}  // namespace

std::uint64_t MaximumClique(const std::vector<std::uint64_t>& adjacency, std::uint64_t allowed) {
  MAGIST3R_CHECK(adjacency.size() <= 64);
  std::vector<std::uint64_t> adj(adjacency.size());
  for (std::size_t i = 0; i < adjacency.size(); ++i)
    adj[i] = adjacency[i] & allowed & ~(std::uint64_t{1} << i);
  if (adjacency.size() < 64) allowed &= (std::uint64_t{1} << adjacency.size()) - 1;
  std::uint64_t best = 0;
  BronKerbosch(0, allowed, 0, adj, &best);
  return best;
}

namespace {

// PCM over n loops, the last the one decided; agree(i, j): are loops i and j
// consistent? The adjacency, every vertex, the largest clique with the last
// loop (counting it) and the largest without it.
struct PcmCliques {
  std::vector<std::uint64_t> adj;
  std::uint64_t all = 0, with = 0, without = 0;
};
template <class Agree>
PcmCliques CliquesAroundLast(int n, const Agree& agree) {
  PcmCliques c;
  c.adj.assign(n, 0);
  for (int i = 0; i < n; ++i)
    for (int j = i + 1; j < n; ++j)
      if (agree(i, j)) {
        c.adj[i] |= std::uint64_t{1} << j;
        c.adj[j] |= std::uint64_t{1} << i;
      }
  c.all = n == 64 ? ~std::uint64_t{0} : (std::uint64_t{1} << n) - 1;
  const std::uint64_t self_bit = std::uint64_t{1} << (n - 1);
  c.with = MaximumClique(c.adj, c.adj[n - 1] | self_bit) | self_bit;
  c.without = MaximumClique(c.adj, c.all & ~self_bit);
  return c;
}

}  // namespace

ComponentLinker::ComponentLinker(const ComponentLinkerOptions& options, PoseGraph* graph)
    : options_(options), graph_(graph) {
  options_.Check();
  MAGIST3R_CHECK(graph_ != nullptr);
}

void ComponentLinker::AddNode(int node, int previous) {
  MAGIST3R_CHECK(node == static_cast<int>(parent_.size()), "nodes are added in order");
  parent_.push_back(node);
  segment_start_.push_back(previous >= 0 ? segment_start_[previous] : node);
  segment_step_.push_back(previous >= 0 ? segment_step_[previous] + 1 : 0);
  if (previous >= 0) parent_[node] = Find(previous);
}

int ComponentLinker::Find(int node) const {
  while (parent_[node] != node) {
    parent_[node] = parent_[parent_[node]];
    node = parent_[node];
  }
  return node;
}

int ComponentLinker::NumPending() const {
  return static_cast<int>(std::count_if(loops_.begin(), loops_.end(),
                                        [](const Stored& s) { return s.status == Status::kPending; }));
}

Sim3d ComponentLinker::Hypothesis(const PoseGraphEdge& e) const {
  return graph_->WorldFromNode(e.target) * e.target_from_source *
         graph_->WorldFromNode(e.source).Inverse();
}

// The query submap's median depth in the frame of the query's component:
// only the query node's world scale belongs here (the depth is in
// query-submap units), not the candidate's.
double ComponentLinker::ReferenceLength(const InterAgentLoop& loop) const {
  return loop.reference_depth * graph_->WorldFromNode(loop.edge.target).scale;
}

Sim3d ComponentLinker::CliqueHypothesis(const std::vector<int>& set, std::uint64_t clique, int target_root) const {
  // Each loop, oriented to move the other component onto target_root's,
  // says where a few points of the region its candidate submap sees belong:
  // its origin and three points about the reference depth in front of it.
  // The Sim(3) that best fits them all (Umeyama) is where the clique as a
  // whole puts the other side; with one loop it is that loop's hypothesis.
  std::vector<Eigen::Vector3d> from, to;
  for (std::uint64_t c = clique; c != 0; c &= c - 1) {
    const InterAgentLoop& l = loops_[set[std::countr_zero(c)]].loop;
    const bool flip = Find(l.edge.target) != target_root;
    const Sim3d h = flip ? Hypothesis(l.edge).Inverse() : Hypothesis(l.edge);
    const int moved = flip ? l.edge.target : l.edge.source;
    // The reference depth is in the query submap's units (the edge's target).
    const double z = flip ? l.reference_depth : l.reference_depth / l.edge.target_from_source.scale;
    const Sim3d w = graph_->WorldFromNode(moved);
    for (const Eigen::Vector3d& local : {Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(0, 0, z),
                                         Eigen::Vector3d(0.5 * z, 0, z), Eigen::Vector3d(0, 0.5 * z, z)}) {
      from.push_back(w * local);
      to.push_back(h * from.back());
    }
  }
  MAGIST3R_CHECK(!from.empty(), "CliqueHypothesis needs a loop");
  // Four non-coplanar points a loop, unless a submap's depth was degenerate:
  // then the newest loop's hypothesis, as without the consensus.
  const Sim3Alignment fit = EstimateSim3(from, to);
  if (fit.success) return fit.dst_from_src;
  const InterAgentLoop& newest = loops_[set.back()].loop;
  return Find(newest.edge.target) == target_root ? Hypothesis(newest.edge) : Hypothesis(newest.edge).Inverse();
}

bool ComponentLinker::Consistent(const InterAgentLoop& a, const InterAgentLoop& b) const {
  // Orient b like a: by components while a's ends lie in two, else by agents.
  bool flip;
  if (Find(a.edge.target) != Find(a.edge.source))
    flip = Find(b.edge.target) != Find(a.edge.target);
  else
    flip = b.target_agent != a.target_agent;
  const Sim3d ha = Hypothesis(a.edge);
  Sim3d hb = Hypothesis(b.edge);
  double ref_b = ReferenceLength(b);
  if (flip) {
    hb = hb.Inverse();
    ref_b *= hb.scale;  // b's query side is a's source side: into a's target frame
  }
  // Inside a linked component, the drift between the loops' ends
  // (pcm_drift): submaps apart on each of the two agents.
  double widen = 1.0;
  if (options_.pcm_drift > 0 && Find(a.edge.target) == Find(a.edge.source))
    widen += options_.pcm_drift * (StepsApart(a.edge.target, flip ? b.edge.source : b.edge.target) +
                                   StepsApart(a.edge.source, flip ? b.edge.target : b.edge.source));
  // Where each puts the source-side submaps of both loops.
  return SameCorrection(ha, hb, graph_->WorldFromNode(a.edge.source).translation,
                        graph_->WorldFromNode(flip ? b.edge.target : b.edge.source).translation,
                        0.5 * (ReferenceLength(a) + ref_b), widen);
}

bool ComponentLinker::SameCorrection(const Sim3d& ha, const Sim3d& hb, const Eigen::Vector3d& pa,
                                     const Eigen::Vector3d& pb, double reference, double widen) const {
  if (RotationAngle(ha.rotation, hb.rotation) >= widen * options_.max_rotation_deg * M_PI / 180) return false;
  if (std::abs(std::log(ha.scale / hb.scale)) >= widen * options_.max_scale_ratio) return false;
  const double tol = widen * options_.max_translation_relative * reference;
  return (ha * pa - hb * pa).norm() < tol && (ha * pb - hb * pb).norm() < tol;
}

bool ComponentLinker::ConsistentOn(const InterAgentLoop& a, const InterAgentLoop& b, int agent) const {
  // The correction each loop asks of the agent's submaps (in the world
  // frame): a source end moves by the hypothesis, a target end by its inverse.
  auto end = [&](const InterAgentLoop& l) { return l.source_agent == agent ? l.edge.source : l.edge.target; };
  auto correction = [&](const InterAgentLoop& l) {
    const Sim3d h = Hypothesis(l.edge);
    return l.source_agent == agent ? h : h.Inverse();
  };
  return SameCorrection(correction(a), correction(b), graph_->WorldFromNode(end(a)).translation,
                        graph_->WorldFromNode(end(b)).translation, 0.5 * (ReferenceLength(a) + ReferenceLength(b)),
                        1.0 + options_.pcm_drift * StepsApart(end(a), end(b)));
}

std::pair<int, int> ComponentLinker::AgentWideCliques(int index, int agent) const {
  const InterAgentLoop& loop = loops_[index].loop;
  const int root = Find(loop.edge.target);
  std::vector<int> set;
  for (int i = static_cast<int>(loops_.size()) - 1;
       i >= 0 && static_cast<int>(set.size()) + 1 < options_.max_loops_per_pair; --i) {
    const Stored& s = loops_[i];
    if (i == index || (s.status != Status::kInGraph && s.status != Status::kPending) ||
        Find(s.loop.edge.target) != root || Find(s.loop.edge.source) != root)
      continue;
    if (s.loop.target_agent == agent || s.loop.source_agent == agent) set.push_back(i);
  }
  set.push_back(index);
  const PcmCliques c = CliquesAroundLast(static_cast<int>(set.size()), [&](int i, int j) {
    return ConsistentOn(loops_[set[i]].loop, loops_[set[j]].loop, agent);
  });
  return {std::popcount(c.without), std::popcount(c.with)};
}

bool ComponentLinker::AgreesWithMap(const InterAgentLoop& loop) const {
  const Sim3d h = Hypothesis(loop.edge);
  const Eigen::Vector3d p = graph_->WorldFromNode(loop.edge.source).translation;
  return RotationAngle(h.rotation, Eigen::Quaterniond::Identity()) <
             options_.max_rotation_deg * M_PI / 180 &&
         std::abs(std::log(h.scale)) < options_.max_scale_ratio &&
         (h * p - p).norm() < options_.max_translation_relative * ReferenceLength(loop);
}

void ComponentLinker::Link(int target_node, int source_node, const Sim3d& target_from_source) {
  const int rt = Find(target_node), rs = Find(source_node);
  if (rt == rs) return;
  const bool world_in_target = world_node_ >= 0 && Find(world_node_) == rt;
  const bool world_in_source = world_node_ >= 0 && Find(world_node_) == rs;
  // Move the component without the world (else the younger one) so the loop holds.
  const bool move_source = world_in_target || (!world_in_source && rs > rt);
  // The loop's hypothesis moves the source's component onto the target's;
  // its inverse moves the target's onto the source's.
  const Sim3d h = graph_->WorldFromNode(target_node) * target_from_source *
                  graph_->WorldFromNode(source_node).Inverse();
  const Sim3d T = move_source ? h : h.Inverse();
  const int moved_root = move_source ? rs : rt;
  LinkRecord record;
  record.fixed_node = move_source ? target_node : source_node;
  record.moved_node = move_source ? source_node : target_node;
  record.fixed_side.assign(graph_->NumNodes(), false);
  record.moved_side.assign(graph_->NumNodes(), false);
  for (int n = 0; n < graph_->NumNodes(); ++n) {
    const int r = Find(n);
    if (r == moved_root) graph_->SetWorldFromNode(n, T * graph_->WorldFromNode(n));
    if (r == rt || r == rs) (r == moved_root ? record.moved_side : record.fixed_side)[segment_start_[n]] = true;
  }
  parent_[moved_root] = move_source ? rt : rs;
  links_.push_back(std::move(record));
}

bool ComponentLinker::ThirdSideJoined(const LinkRecord& l) const {
  int root = -1;
  for (int n = 0; n < graph_->NumNodes() && root < 0; ++n)
    if (OnSide(l.fixed_side, n)) root = Find(n);
  for (int n = 0; n < graph_->NumNodes(); ++n)
    if (Find(n) == root && !OnSide(l.fixed_side, n) && !OnSide(l.moved_side, n)) return true;
  return false;
}

void ComponentLinker::RemoveLink(LinkRecord* l, Status status, bool all, LinkDecision* d) {
  auto crosses = [&](const PoseGraphEdge& e) {
    return (OnSide(l->fixed_side, e.target) && OnSide(l->moved_side, e.source)) ||
           (OnSide(l->moved_side, e.target) && OnSide(l->fixed_side, e.source));
  };
  d->removed = graph_->RemoveEdges(crosses);
  for (Stored& st : loops_) {
    if (!crosses(st.loop.edge)) continue;
    if (!all && st.status != Status::kInGraph && st.status != Status::kOutvoted) continue;
    d->left.push_back(st.loop.id);
    st.status = status;
  }
  l->undone = true;
  ++undone_links_;
  // The components anew from the graph's edges (the moved side keeps the
  // poses the link gave it, outside the world).
  const PoseGraphComponents c = graph_->ConnectedComponents();
  for (int n = 0; n < graph_->NumNodes(); ++n) parent_[n] = c.nodes[c.component_of_node[n]].front();
}

bool ComponentLinker::Unlink(const InterAgentLoop& loop, int clique, LinkDecision* d, int* holding) {
  for (int k = static_cast<int>(links_.size()) - 1; k >= 0; --k) {
    LinkRecord& l = links_[k];
    if (l.undone) continue;
    auto crosses = [&](const PoseGraphEdge& e) {
      return (OnSide(l.fixed_side, e.target) && OnSide(l.moved_side, e.source)) ||
             (OnSide(l.moved_side, e.target) && OnSide(l.fixed_side, e.source));
    };
    if (!crosses(loop.edge)) continue;
    // Provisional only while no third side has joined the component.
    if (ThirdSideJoined(l)) return false;
    // The link holds by every edge between its sides (of any pair of agents).
    *holding = static_cast<int>(std::count_if(graph_->edges().begin(), graph_->edges().end(), crosses));
    if (clique < *holding) return false;
    RemoveLink(&l, Status::kPending, /*all=*/false, d);
    return true;
  }
  return false;
}

std::vector<ProvisionalLink> ComponentLinker::ProvisionalLinks() const {
  std::vector<ProvisionalLink> out;
  for (int k = 0; k < static_cast<int>(links_.size()); ++k) {
    const LinkRecord& l = links_[k];
    if (l.undone || ThirdSideJoined(l)) continue;
    ProvisionalLink p;
    p.index = k;
    p.fixed_node = l.fixed_node;
    p.moved_node = l.moved_node;
    p.loops = l.loops;
    for (int n = 0; n < graph_->NumNodes(); ++n) {
      if (OnSide(l.fixed_side, n)) p.fixed_nodes.push_back(n);
      else if (OnSide(l.moved_side, n)) p.moved_nodes.push_back(n);
    }
    out.push_back(std::move(p));
  }
  return out;
}

LinkDecision ComponentLinker::UndoRefutedLink(int index) {
  MAGIST3R_CHECK(index >= 0 && index < static_cast<int>(links_.size()) && !links_[index].undone);
  LinkDecision d;
  RemoveLink(&links_[index], Status::kRejected, /*all=*/true, &d);
  d.outcome = LinkOutcome::kUnlinked;
  return d;
}

LinkDecision ComponentLinker::AddLoop(const InterAgentLoop& loop, const Validator& validate) {
  MAGIST3R_CHECK(loop.edge.target < static_cast<int>(parent_.size()) &&
                 loop.edge.source < static_cast<int>(parent_.size()));
  loops_.push_back({loop, Status::kPending});
  return Decide(static_cast<int>(loops_.size()) - 1, validate, /*final=*/false);
}

std::vector<int> ComponentLinker::ComponentSizes() const {
  std::vector<int> size(parent_.size(), 0);
  for (int i = 0; i < static_cast<int>(parent_.size()); ++i) ++size[Find(i)];
  return size;
}

std::vector<std::pair<int, LinkDecision>> ComponentLinker::RetryDeferred(const Validator& validate, bool final) {
  std::vector<std::pair<int, LinkDecision>> out;
  if (NumDeferred() == 0) return out;
  // By root, counted once (a decision that links or unlinks changes them).
  std::vector<int> size = ComponentSizes();
  // The loops of a refused link's clique wait again (they take part in PCM).
  auto release = [&](int i) {
    for (int j = 0; j < static_cast<int>(loops_.size()); ++j)
      if (j == i || (loops_[j].refused_by == i && loops_[j].status == Status::kRefused)) {
        loops_[j].status = Status::kPending;
        loops_[j].refused_by = -1;
      }
    loops_[i].refused_size = -1;
  };
  for (int i = 0; i < static_cast<int>(loops_.size()); ++i) {
    Stored& s = loops_[i];
    const bool refused = s.status == Status::kRefused && s.refused_size >= 0;
    if (!refused && (s.deferred_views < 0 || s.status != Status::kPending)) continue;
    const int rt = Find(s.loop.edge.target), rs = Find(s.loop.edge.source);
    if (rt == rs) {
      // Linked meanwhile by other loops: it waits as any pending loop of a
      // linked pair (the next loop of its two agents reconsiders it).
      if (refused) release(i);
      s.deferred_views = -1;
      continue;
    }
    if (refused) {
      if (size[rt] + size[rs] < s.refused_size + options_.refused_retry_submaps) continue;
      release(i);
    } else if (!final && std::min(size[rt], size[rs]) <= s.deferred_views) {
      continue;
    }
    LinkDecision d = Decide(i, validate, final);
    d.after_refusal = refused;
    if (d.outcome == LinkOutcome::kLinked || d.outcome == LinkOutcome::kUnlinked) size = ComponentSizes();
    out.emplace_back(loops_[i].loop.id, std::move(d));
  }
  return out;
}

int ComponentLinker::NumDeferred() const {
  int n = 0;
  for (const Stored& s : loops_)
    n += (s.deferred_views >= 0 && s.status == Status::kPending) ||
         (s.status == Status::kRefused && s.refused_size >= 0);
  return n;
}

LinkDecision ComponentLinker::Decide(int index, const Validator& validate, bool final) {
  const InterAgentLoop loop = loops_[index].loop;
  LinkDecision d;
  const int rt = Find(loop.edge.target), rs = Find(loop.edge.source);
  const bool linked = rt == rs;
  // The loops this one competes with: before a link, those between the same
  // two components; after it, those between the same two agents.
  std::vector<int> set;
  for (int i = static_cast<int>(loops_.size()) - 1;
       i >= 0 && static_cast<int>(set.size()) + 1 < options_.max_loops_per_pair; --i) {
    const Stored& s = loops_[i];
    if (i == index || s.status == Status::kRejected || s.status == Status::kRefused) continue;
    const int t = Find(s.loop.edge.target), u = Find(s.loop.edge.source);
    bool same;
    if (!linked)
      same = (t == rt && u == rs) || (t == rs && u == rt);
    else
      same = t == rt && u == rt &&
             ((s.loop.target_agent == loop.target_agent && s.loop.source_agent == loop.source_agent) ||
              (s.loop.target_agent == loop.source_agent && s.loop.source_agent == loop.target_agent));
    if (same) set.push_back(i);
  }
  std::reverse(set.begin(), set.end());
  set.push_back(index);
  const int n = static_cast<int>(set.size());
  const PcmCliques cliques = CliquesAroundLast(
      n, [&](int i, int j) { return Consistent(loops_[set[i]].loop, loops_[set[j]].loop); });
  const std::vector<std::uint64_t>& adj = cliques.adj;
  const std::uint64_t all = cliques.all, with = cliques.with;
  d.clique = std::popcount(with);
  d.contradicted = std::popcount(cliques.without);
  Stored& mine = loops_[index];
  mine.deferred_views = -1;
  auto enter_clique = [&] {
    for (std::uint64_t c = with; c != 0; c &= c - 1) {
      Stored& s = loops_[set[std::countr_zero(c)]];
      if (s.status == Status::kInGraph) continue;
      s.status = Status::kInGraph;
      graph_->AddEdge(s.loop.edge);
      d.entered.push_back(s.loop.id);
    }
  };

  if (linked) {
    const bool agrees = AgreesWithMap(loop);
    // A clique that disputes the link as strongly as its loops in the graph hold it.
    int in_graph = 0;
    bool with_holds_graph = false;
    for (int i = 0; i < n; ++i)
      if (loops_[set[i]].status == Status::kInGraph) {
        ++in_graph;
        with_holds_graph = with_holds_graph || ((with >> i) & 1);
      }
    int holding = 0;
    if (options_.undo_ambiguous_links && !agrees && !with_holds_graph && in_graph > 0 &&
        d.clique >= std::max(options_.min_link_loops, in_graph) && Unlink(loop, d.clique, &d, &holding)) {
      d.outcome = LinkOutcome::kUnlinked;
      d.reason = StrCat("PCM: ", d.clique, " mutually consistent loops contradict the link that ", holding,
                        " edges in the graph hold: ambiguous, the link is undone");
      return d;
    }
    if (d.clique >= d.contradicted + (agrees ? 0 : 1) &&
        (d.clique >= options_.min_link_loops || agrees)) {
      if (!agrees && options_.pcm_agent_wide) {
        for (const int agent : {loop.target_agent, loop.source_agent}) {
          const auto [against, with_it] = AgentWideCliques(index, agent);
          if (against >= options_.min_link_loops && against > with_it) {
            // It waits: loops that agree with it may yet outnumber them.
            d.outcome = LinkOutcome::kPending;
            d.contradicted = against;
            d.reason = StrCat("PCM: waits, ", against, " mutually consistent loops of one of its agents disagree (",
                              with_it, " agree with it)");
            return d;
          }
        }
      }
      enter_clique();
      d.outcome = LinkOutcome::kAdded;
    } else if (d.contradicted >= options_.min_link_loops && d.contradicted > d.clique) {
      // Kept as evidence against the link (a provisional link can be undone).
      mine.status = options_.undo_ambiguous_links ? Status::kOutvoted : Status::kRejected;
      d.outcome = LinkOutcome::kRejected;
      d.reason = StrCat("PCM: inconsistent with ", d.contradicted,
                        " mutually consistent loops between the same agents");
    } else {
      d.outcome = LinkOutcome::kPending;
      d.reason = "PCM: waits for loops that agree with it";
    }
    return d;
  }

  const bool enough = d.clique >= options_.min_link_loops;
  const bool single = !enough && options_.single_loop_min_views > 0 && validate;
  // Two competing cliques (the largest that shares no loop with this one's):
  // the larger links only by the ambiguity ratio.
  // (With a ratio of 1, clique > contradicted already implies it: not searched.)
  const int rival = options_.ambiguity_ratio > 1 ? std::popcount(MaximumClique(adj, all & ~with)) : 0;
  const bool competing = rival >= options_.min_link_loops;
  const bool dominant = d.clique > d.contradicted && (!competing || d.clique >= options_.ambiguity_ratio * rival);
  if ((enough || single) && dominant) {
    // The link moves the source's component onto the target's: checked, and
    // made, where the clique's loops together put it (clique_consensus), else
    // where the newest loop alone does.
    const Sim3d link_hypothesis =
        options_.clique_consensus ? CliqueHypothesis(set, with, rt) : Hypothesis(loop.edge);
    d.check = validate ? validate(rt, rs, link_hypothesis, loop.edge.target, loop.edge.source) : LinkCheck{};
    // (At the end of the run every side holds all the views it will have:
    // the minimum views no longer hold a link back.)
    const int views = std::min(d.check.views_fixed, d.check.views_moved);
    if (single && d.check.ok && !final && views < options_.single_loop_min_views) {
      mine.deferred_views = views;
      d.outcome = LinkOutcome::kPending;
      d.reason = StrCat("PCM: ", d.clique, " consistent loop; a single-loop link needs ",
                        options_.single_loop_min_views, " submaps a side in the free-space check, it had ",
                        d.check.views_fixed, " and ", d.check.views_moved);
      return d;
    }
    bool other_views = false;
    for (std::uint64_t c = with; c != 0; c &= c - 1)
      other_views = other_views || loops_[set[std::countr_zero(c)]].loop.from_other_views;
    if (!single && validate && d.check.ok && options_.link_min_views > 0 && other_views && !final &&
        views < options_.link_min_views) {
      mine.deferred_views = views;
      d.outcome = LinkOutcome::kPending;
      d.reason = StrCat("PCM: ", d.clique, " consistent loops, some on views other than the keyframes; a link needs ",
                        options_.link_min_views,
                        " submaps a side in the free-space check, it had ", d.check.views_fixed, " and ",
                        d.check.views_moved);
      return d;
    }
    if (!d.check.ok) {
      // Rejected for good, or waiting for the link's retry once the sides
      // have grown (refused_retry_submaps).
      const bool retry = options_.refused_retry_submaps > 0;
      for (std::uint64_t c = with; c != 0; c &= c - 1) {
        Stored& s = loops_[set[std::countr_zero(c)]];
        s.status = retry ? Status::kRefused : Status::kRejected;
        s.refused_by = retry && &s != &mine ? index : -1;
        s.refused_size = -1;
      }
      if (retry) {
        const std::vector<int> size = ComponentSizes();
        mine.refused_size = size[rt] + size[rs];
      }
      d.outcome = LinkOutcome::kRefused;
      d.reason = d.check.failure;
      return d;
    }
    // The edge that puts the source's node where link_hypothesis moves it.
    Link(loop.edge.target, loop.edge.source,
         options_.clique_consensus ? graph_->WorldFromNode(loop.edge.target).Inverse() * link_hypothesis *
                                         graph_->WorldFromNode(loop.edge.source)
                                   : loop.edge.target_from_source);
    links_.back().loops = d.clique;
    enter_clique();
    d.outcome = LinkOutcome::kLinked;
    return d;
  }
  d.outcome = LinkOutcome::kPending;
  d.reason = d.clique < options_.min_link_loops
                 ? StrCat("PCM: ", d.clique, " consistent loop", d.clique == 1 ? "" : "s", ", a link needs ",
                          options_.min_link_loops)
                 : d.clique <= d.contradicted
                       ? StrCat("PCM: as many loops (", d.contradicted, ") disagree with it")
                       : StrCat("PCM: ", rival, " mutually consistent loops disagree with its ", d.clique,
                                "; competing cliques link at ", options_.ambiguity_ratio, " times as many");
  return d;
}

}  // namespace magist3r
