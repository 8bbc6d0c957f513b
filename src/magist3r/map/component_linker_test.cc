#include "magist3r/map/component_linker.h"

#include <bit>
#include <cmath>

#include <gtest/gtest.h>

#include "magist3r/map/link_validator.h"
#include "magist3r/util/check.h"

namespace magist3r {
namespace {

Sim3d Pose(double s, double yaw_deg, const Eigen::Vector3d& t) {
  return Sim3d(s, Eigen::Quaterniond(Eigen::AngleAxisd(yaw_deg * M_PI / 180, Eigen::Vector3d::UnitZ())), t);
}

TEST(MaximumClique, FindsTheLargestSetOfMutuallyAdjacentVertices) {
  // Triangle 0-1-2, edge 3-4, 2-3.
  std::vector<std::uint64_t> adj(5, 0);
  auto edge = [&](int a, int b) {
    adj[a] |= std::uint64_t{1} << b;
    adj[b] |= std::uint64_t{1} << a;
  };
  edge(0, 1), edge(1, 2), edge(0, 2), edge(3, 4), edge(2, 3);
  EXPECT_EQ(MaximumClique(adj, 0b11111), 0b00111u);
  EXPECT_EQ(std::popcount(MaximumClique(adj, 0b11110)), 2);
  EXPECT_EQ(MaximumClique(adj, 0b10000), 0b10000u);
  EXPECT_EQ(MaximumClique(adj, 0), 0u);
}

// Two agents walking side by side: agent A's submaps (nodes 0-5) in the world
// frame, agent B's (nodes 6-11) in a frame of their own, rotated, shifted and
// scaled; B's submap units are `b_units` times the world's.
struct TwoAgents {
  PoseGraph graph;
  std::vector<Sim3d> truth;  // world_from_node
  Sim3d b_frame_in_world = Pose(1.7, 35, Eigen::Vector3d(4, -2, 0.5));
  static constexpr int kPerAgent = 6;

  explicit TwoAgents(double b_units = 1.0) {
    for (int k = 0; k < 2 * kPerAgent; ++k) {
      const bool b = k >= kPerAgent;
      const int i = k % kPerAgent;
      truth.push_back(Pose(b ? b_units : 1.0, 10.0 * i, Eigen::Vector3d(0.8 * i, b ? 1.0 : 0.0, 0)));
      graph.AddNode(b ? b_frame_in_world.Inverse() * truth.back() : truth.back(), k == 0);
    }
    for (int k = 1; k < 2 * kPerAgent; ++k) {
      if (k == kPerAgent) continue;
      PoseGraphEdge e;
      e.target = k - 1;
      e.source = k;
      e.target_from_source = graph.WorldFromNode(k - 1).Inverse() * graph.WorldFromNode(k);
      graph.AddEdge(e);
    }
  }
  // A loop A_i <- B_j: the true relative pose, optionally wrong by `error`
  // (applied in the query submap's frame).
  InterAgentLoop Loop(int i, int j, const Sim3d& error = Sim3d(), int id = 0) const {
    InterAgentLoop l;
    l.edge.target = i;
    l.edge.source = kPerAgent + j;
    l.edge.type = PoseGraphEdgeType::kInterAgentLoop;
    l.edge.target_from_source = error * truth[i].Inverse() * truth[kPerAgent + j];
    l.target_agent = 0;
    l.source_agent = 1;
    l.reference_depth = 1.0;
    l.id = id;
    return l;
  }
};

void AddNodes(ComponentLinker& linker) {
  for (int k = 0; k < 2 * TwoAgents::kPerAgent; ++k)
    linker.AddNode(k, k == 0 || k == TwoAgents::kPerAgent ? -1 : k - 1);
}

// A look-alike place: a loop that verified but puts B 1.5 m and 40 degrees off.
const Sim3d kLookAlike = Pose(1.0, 40, Eigen::Vector3d(1.5, 0.5, 0));

TEST(ComponentLinker, PlantedLookAlikeLoopIsRejectedBeforeAndAfterLinking) {
  TwoAgents s;
  ComponentLinker linker(ComponentLinkerOptions{}, &s.graph);
  linker.SetWorldNode(0);
  AddNodes(linker);
  int validations = 0;
  auto validate = [&](int, int, const Sim3d&, int, int) {
    ++validations;
    return LinkCheck{};
  };
  const int edges = s.graph.NumEdges();
  // Before the link: the look-alike loop comes first and waits.
  LinkDecision d = linker.AddLoop(s.Loop(1, 1, kLookAlike, 100), validate);
  EXPECT_EQ(d.outcome, LinkOutcome::kPending) << d.reason;
  d = linker.AddLoop(s.Loop(2, 2, Sim3d(), 1), validate);
  EXPECT_EQ(d.outcome, LinkOutcome::kPending) << "one against one is no majority: " << d.reason;
  d = linker.AddLoop(s.Loop(4, 3, Sim3d(), 2), validate);
  ASSERT_EQ(d.outcome, LinkOutcome::kLinked) << d.reason;
  EXPECT_EQ(d.clique, 2);
  EXPECT_EQ(validations, 1);
  EXPECT_EQ(s.graph.NumEdges(), edges + 2);
  std::vector<int> entered = d.entered;
  std::sort(entered.begin(), entered.end());
  EXPECT_EQ(entered, (std::vector<int>{1, 2})) << "the look-alike loop stays out of the graph";
  // B moved onto A where the true loops put it.
  for (int k = TwoAgents::kPerAgent; k < 2 * TwoAgents::kPerAgent; ++k)
    EXPECT_LT((s.graph.WorldFromNode(k).translation - s.truth[k].translation).norm(), 1e-6);
  // After the link: another look-alike loop between the same agents is
  // rejected, a true one enters the graph.
  d = linker.AddLoop(s.Loop(5, 0, kLookAlike, 101), validate);
  EXPECT_EQ(d.outcome, LinkOutcome::kRejected) << d.reason;
  EXPECT_EQ(s.graph.NumEdges(), edges + 2);
  d = linker.AddLoop(s.Loop(3, 5, Sim3d(), 3), validate);
  EXPECT_EQ(d.outcome, LinkOutcome::kAdded) << d.reason;
  EXPECT_EQ(s.graph.NumEdges(), edges + 3);
  EXPECT_EQ(validations, 1);
}

// A link made on two look-alike loops (consistent with each other) is
// provisional: once two true loops that contradict it agree with each other
// it is undone, B leaves the world and the graph loses the link's edges; the
// two sides link again, on the true loops, when those are twice as many as
// the look-alike ones. With the rule off the false link stays.
TEST(ComponentLinker, ALinkThatAsManyLoopsDisputeIsUndone) {
  for (const bool undo : {true, false}) {
    SCOPED_TRACE(undo ? "undo on" : "undo off");
    TwoAgents s;
    ComponentLinkerOptions o;
    o.undo_ambiguous_links = undo;
    o.ambiguity_ratio = undo ? 2.0 : 1.0;
    ComponentLinker linker(o, &s.graph);
    linker.SetWorldNode(0);
    AddNodes(linker);
    auto ok = [](int, int, const Sim3d&, int, int) { return LinkCheck{}; };
    const int edges = s.graph.NumEdges();
    ASSERT_EQ(linker.AddLoop(s.Loop(1, 1, kLookAlike, 100), ok).outcome, LinkOutcome::kPending);
    ASSERT_EQ(linker.AddLoop(s.Loop(2, 2, kLookAlike, 101), ok).outcome, LinkOutcome::kLinked);
    const int b = TwoAgents::kPerAgent;
    EXPECT_GT((s.graph.WorldFromNode(b + 3).translation - s.truth[b + 3].translation).norm(), 0.5);
    // The first true loop is outvoted (one against two in the graph).
    LinkDecision d = linker.AddLoop(s.Loop(3, 3, Sim3d(), 1), ok);
    EXPECT_EQ(d.outcome, LinkOutcome::kRejected) << d.reason;
    d = linker.AddLoop(s.Loop(4, 4, Sim3d(), 2), ok);
    if (!undo) {
      EXPECT_EQ(d.outcome, LinkOutcome::kRejected) << d.reason;
      EXPECT_TRUE(linker.SameComponent(0, b));
      continue;
    }
    ASSERT_EQ(d.outcome, LinkOutcome::kUnlinked) << d.reason;
    EXPECT_NE(d.reason.find("2 mutually consistent loops contradict the link that 2 edges in the graph hold"),
              std::string::npos)
        << d.reason;
    EXPECT_FALSE(linker.SameComponent(0, b));
    EXPECT_TRUE(linker.SameComponent(b, b + 5)) << "B's own chain holds";
    EXPECT_EQ(s.graph.NumEdges(), edges);
    ASSERT_EQ(d.removed.size(), 2u);
    std::vector<int> left = d.left;
    std::sort(left.begin(), left.end());
    EXPECT_EQ(left, (std::vector<int>{1, 100, 101})) << "the link's loops and the outvoted one wait again";
    EXPECT_EQ(linker.NumUndoneLinks(), 1);
    // Three true against two look-alike loops: not yet 2:1.
    d = linker.AddLoop(s.Loop(5, 5, Sim3d(), 3), ok);
    EXPECT_EQ(d.outcome, LinkOutcome::kPending) << d.reason;
    EXPECT_NE(d.reason.find("competing cliques"), std::string::npos) << d.reason;
    d = linker.AddLoop(s.Loop(0, 0, Sim3d(), 4), ok);
    ASSERT_EQ(d.outcome, LinkOutcome::kLinked) << d.reason;
    EXPECT_EQ(d.clique, 4);
    EXPECT_TRUE(linker.SameComponent(0, b));
    for (int k = b; k < 2 * b; ++k)
      EXPECT_LT((s.graph.WorldFromNode(k).translation - s.truth[k].translation).norm(), 1e-6) << k;
  }
}

// --revalidate-links: a link made while few views could contradict it is
// undone when a later free-space check refuses it; its loops are rejected
// for good, and loops that agree with the truth link the sides again.
TEST(ComponentLinker, ALinkRefutedByLaterViewsIsUndoneAndItsLoopsStayOut) {
  TwoAgents s;
  ComponentLinker linker(ComponentLinkerOptions{}, &s.graph);
  linker.SetWorldNode(0);
  AddNodes(linker);
  auto ok = [](int, int, const Sim3d&, int, int) { return LinkCheck{}; };
  const int b = TwoAgents::kPerAgent;
  const int edges = s.graph.NumEdges();
  EXPECT_TRUE(linker.ProvisionalLinks().empty());
  ASSERT_EQ(linker.AddLoop(s.Loop(1, 1, kLookAlike, 100), ok).outcome, LinkOutcome::kPending);
  ASSERT_EQ(linker.AddLoop(s.Loop(2, 2, kLookAlike, 101), ok).outcome, LinkOutcome::kLinked);
  const std::vector<ProvisionalLink> links = linker.ProvisionalLinks();
  ASSERT_EQ(links.size(), 1u);
  EXPECT_EQ(links[0].fixed_nodes.size(), static_cast<std::size_t>(b));
  EXPECT_EQ(links[0].moved_nodes.size(), static_cast<std::size_t>(b));
  EXPECT_EQ(links[0].fixed_node, 2) << "the linking loop's end on the world's side";
  EXPECT_EQ(links[0].moved_node, b + 2);
  EXPECT_EQ(links[0].loops, 2);

  const LinkDecision d = linker.UndoRefutedLink(links[0].index);
  EXPECT_EQ(d.outcome, LinkOutcome::kUnlinked);
  EXPECT_FALSE(linker.SameComponent(0, b));
  EXPECT_TRUE(linker.SameComponent(b, 2 * b - 1)) << "B's own chain holds";
  EXPECT_EQ(s.graph.NumEdges(), edges);
  EXPECT_EQ(d.removed.size(), 2u);
  std::vector<int> left = d.left;
  std::sort(left.begin(), left.end());
  EXPECT_EQ(left, (std::vector<int>{100, 101}));
  EXPECT_EQ(linker.NumPending(), 0) << "the refuted loops do not wait to link again";
  EXPECT_TRUE(linker.ProvisionalLinks().empty());
  // A third look-alike loop alone cannot bring the link back ...
  EXPECT_EQ(linker.AddLoop(s.Loop(3, 3, kLookAlike, 102), ok).outcome, LinkOutcome::kPending);
  // ... two true ones link the sides where they belong.
  ASSERT_EQ(linker.AddLoop(s.Loop(4, 4, Sim3d(), 1), ok).outcome, LinkOutcome::kPending);
  ASSERT_EQ(linker.AddLoop(s.Loop(5, 5, Sim3d(), 2), ok).outcome, LinkOutcome::kLinked);
  for (int k = b; k < 2 * b; ++k)
    EXPECT_LT((s.graph.WorldFromNode(k).translation - s.truth[k].translation).norm(), 1e-6) << k;
}

TEST(ComponentLinker, ALoneLoopAfterALinkEntersOnlyIfTheMapAgrees) {
  TwoAgents s;
  ComponentLinker linker(ComponentLinkerOptions{}, &s.graph);
  linker.SetWorldNode(0);
  AddNodes(linker);
  auto ok = [](int, int, const Sim3d&, int, int) { return LinkCheck{}; };
  ASSERT_EQ(linker.AddLoop(s.Loop(0, 0, Sim3d(), 1), ok).outcome, LinkOutcome::kPending);
  ASSERT_EQ(linker.AddLoop(s.Loop(1, 1, Sim3d(), 2), ok).outcome, LinkOutcome::kLinked);
  EXPECT_TRUE(linker.AgreesWithMap(s.Loop(2, 4)));
  EXPECT_FALSE(linker.AgreesWithMap(s.Loop(2, 4, kLookAlike)));
}

// Three agents side by side (nodes 0-5, 6-11, 12-17), each in a frame of
// its own; agent 0's is the world.
struct ThreeAgents {
  PoseGraph graph;
  std::vector<Sim3d> truth;  // world_from_node
  static constexpr int kPerAgent = 6;
  static int Node(int agent, int submap) { return agent * kPerAgent + submap; }

  ThreeAgents() {
    const Sim3d frames[3] = {Sim3d(), Pose(1.7, 35, Eigen::Vector3d(4, -2, 0.5)),
                             Pose(0.6, -50, Eigen::Vector3d(-3, 1, 0))};
    for (int a = 0; a < 3; ++a)
      for (int i = 0; i < kPerAgent; ++i) {
        truth.push_back(Pose(1.0, 10.0 * i, Eigen::Vector3d(0.8 * i, 1.0 * a, 0)));
        graph.AddNode(frames[a].Inverse() * truth.back(), a == 0 && i == 0);
        if (i == 0) continue;
        PoseGraphEdge e;
        e.target = Node(a, i - 1);
        e.source = Node(a, i);
        e.target_from_source = graph.WorldFromNode(e.target).Inverse() * graph.WorldFromNode(e.source);
        graph.AddEdge(e);
      }
  }
  // A loop (agent a, submap i) <- (agent b, submap j), wrong by `error`.
  InterAgentLoop Loop(int a, int i, int b, int j, const Sim3d& error = Sim3d(), int id = 0) const {
    InterAgentLoop l;
    l.edge.target = Node(a, i);
    l.edge.source = Node(b, j);
    l.edge.type = PoseGraphEdgeType::kInterAgentLoop;
    l.edge.target_from_source = error * truth[Node(a, i)].Inverse() * truth[Node(b, j)];
    l.target_agent = a;
    l.source_agent = b;
    l.id = id;
    return l;
  }
};

// --pcm-agent-wide: agents 1 and 2 each joined agent 0's map on two loops,
// and one loop between 1 and 2 agrees. Two look-alike loops between 1 and 2
// from neighbouring submaps agree with each other and outvote that one loop
// of their pair; every loop of agent 1 with agent 0 holds agent 1 where it
// is. Without the rule the look-alike pair enters; with it, it waits (loops
// that agree with it may yet outnumber those), and a true loop of the pair
// still enters.
TEST(ComponentLinker, ALoopOntoALookAlikePlaceFacesEveryLoopOfItsAgents) {
  for (const bool wide : {false, true}) {
    SCOPED_TRACE(wide);
    ThreeAgents s;
    ComponentLinkerOptions o;
    o.pcm_agent_wide = wide;
    ComponentLinker linker(o, &s.graph);
    linker.SetWorldNode(0);
    for (int a = 0; a < 3; ++a)
      for (int i = 0; i < ThreeAgents::kPerAgent; ++i)
        linker.AddNode(ThreeAgents::Node(a, i), i == 0 ? -1 : ThreeAgents::Node(a, i - 1));
    auto ok = [](int, int, const Sim3d&, int, int) { return LinkCheck{}; };
    ASSERT_EQ(linker.AddLoop(s.Loop(0, 1, 1, 1, Sim3d(), 1), ok).outcome, LinkOutcome::kPending);
    ASSERT_EQ(linker.AddLoop(s.Loop(0, 2, 1, 2, Sim3d(), 2), ok).outcome, LinkOutcome::kLinked);
    ASSERT_EQ(linker.AddLoop(s.Loop(0, 3, 2, 3, Sim3d(), 3), ok).outcome, LinkOutcome::kPending);
    ASSERT_EQ(linker.AddLoop(s.Loop(0, 4, 2, 4, Sim3d(), 4), ok).outcome, LinkOutcome::kLinked);
    ASSERT_EQ(linker.AddLoop(s.Loop(1, 0, 2, 0, Sim3d(), 5), ok).outcome, LinkOutcome::kAdded);
    const int edges = s.graph.NumEdges();
    // Agent 1's submaps 4 and 5 onto agent 2's submap 3, 1.5 m and 40
    // degrees off: one hypothesis, so the two agree with each other.
    ASSERT_FALSE(linker.AgreesWithMap(s.Loop(2, 3, 1, 4, kLookAlike)));
    EXPECT_EQ(linker.AddLoop(s.Loop(2, 3, 1, 4, kLookAlike, 6), ok).outcome, LinkOutcome::kPending);
    const LinkDecision d = linker.AddLoop(s.Loop(2, 3, 1, 5, kLookAlike, 7), ok);
    if (!wide) {
      EXPECT_EQ(d.outcome, LinkOutcome::kAdded) << "two against the pair's one: " << d.reason;
      EXPECT_EQ(s.graph.NumEdges(), edges + 2);
    } else {
      EXPECT_EQ(d.outcome, LinkOutcome::kPending) << d.reason;
      EXPECT_NE(d.reason.find("of one of its agents"), std::string::npos) << d.reason;
      EXPECT_EQ(d.contradicted, 3) << "agent 1's loops with agent 0 and with agent 2";
      EXPECT_EQ(s.graph.NumEdges(), edges);
      EXPECT_EQ(linker.AddLoop(s.Loop(2, 1, 1, 1, Sim3d(), 8), ok).outcome, LinkOutcome::kAdded);
      EXPECT_EQ(s.graph.NumEdges(), edges + 1);
    }
  }
}

// --pcm-drift: two loops between the same agents, four submaps apart on
// each, that ask corrections 8 degrees apart (the drift between them) are
// inconsistent at fixed tolerances (5 degrees) and consistent once they grow
// with the submaps between the loops' ends (by 10 % a submap, 80 % here);
// loops at the same submaps are not widened.
TEST(ComponentLinker, PcmToleranceGrowsWithTheSubmapsBetweenTwoLoops) {
  for (const double drift : {0.0, 0.1}) {
    SCOPED_TRACE(drift);
    TwoAgents s;
    ComponentLinkerOptions o;
    o.pcm_drift = drift;
    ComponentLinker linker(o, &s.graph);
    linker.SetWorldNode(0);
    AddNodes(linker);
    auto ok = [](int, int, const Sim3d&, int, int) { return LinkCheck{}; };
    ASSERT_EQ(linker.AddLoop(s.Loop(0, 0, Sim3d(), 1), ok).outcome, LinkOutcome::kPending);
    ASSERT_EQ(linker.AddLoop(s.Loop(1, 1, Sim3d(), 2), ok).outcome, LinkOutcome::kLinked);
    const Sim3d bent = Pose(1.0, 8, Eigen::Vector3d::Zero());
    EXPECT_EQ(linker.Consistent(s.Loop(1, 1), s.Loop(5, 5, bent)), drift > 0) << "4 + 4 submaps apart";
    EXPECT_FALSE(linker.Consistent(s.Loop(5, 5), s.Loop(5, 5, bent))) << "no submap apart";
    EXPECT_TRUE(linker.ConsistentOn(s.Loop(1, 1), s.Loop(1, 1, Pose(1.0, 2, Eigen::Vector3d::Zero())), 1));
    // Compared on B alone: 4 submaps apart, the tolerances grow by 40 %.
    EXPECT_FALSE(linker.ConsistentOn(s.Loop(1, 1), s.Loop(5, 5, bent), 1));
    const Sim3d less = Pose(1.0, 6, Eigen::Vector3d::Zero());
    EXPECT_EQ(linker.ConsistentOn(s.Loop(1, 1), s.Loop(5, 5, less), 1), drift > 0) << "4 submaps apart on B";
  }
}

TEST(ComponentLinker, ARefusedLinkLeavesTheComponentsApart) {
  TwoAgents s;
  ComponentLinker linker(ComponentLinkerOptions{}, &s.graph);
  linker.SetWorldNode(0);
  AddNodes(linker);
  auto refuse = [](int, int, const Sim3d&, int, int) { return LinkCheck{false, 0.6, "free space"}; };
  linker.AddLoop(s.Loop(0, 0, Sim3d(), 1), refuse);
  const LinkDecision d = linker.AddLoop(s.Loop(1, 1, Sim3d(), 2), refuse);
  EXPECT_EQ(d.outcome, LinkOutcome::kRefused);
  EXPECT_FALSE(linker.SameComponent(0, TwoAgents::kPerAgent));
  EXPECT_EQ(linker.NumPending(), 0) << "the refused clique does not come back";
}

// A link validator whose check compared `fixed` and `moved` submaps a side
// and accepts (ok) or refuses.
std::function<LinkCheck(int, int, const Sim3d&, int, int)> ViewsCheck(int fixed, int moved, bool ok = true) {
  return [=](int, int, const Sim3d&, int, int) {
    LinkCheck c;
    c.ok = ok;
    c.violation = ok ? 0.01 : 0.6;
    c.failure = ok ? "" : "free space";
    c.views_fixed = fixed;
    c.views_moved = moved;
    return c;
  };
}

// --link-min-views: consistent loops, one of them verified on views other
// than the keyframes, link only when the free-space check compared enough
// submaps on each side; with fewer they wait, and the next loop between the
// components proposes the link again. Keyframe loops alone link at once.
TEST(ComponentLinker, ALinkOnOtherViewsWaitsForEnoughViewsOnEachSide) {
  ComponentLinkerOptions o;
  o.link_min_views = 4;
  const auto check = [](int fixed, int moved) { return ViewsCheck(fixed, moved); };
  TwoAgents s;
  ComponentLinker linker(o, &s.graph);
  linker.SetWorldNode(0);
  AddNodes(linker);
  InterAgentLoop from_ends = s.Loop(1, 1, Sim3d(), 1);
  from_ends.from_other_views = true;
  LinkDecision d = linker.AddLoop(from_ends, check(2, 2));
  EXPECT_EQ(d.outcome, LinkOutcome::kPending);
  d = linker.AddLoop(s.Loop(3, 2, Sim3d(), 2), check(5, 3));
  EXPECT_EQ(d.outcome, LinkOutcome::kPending) << d.reason;
  EXPECT_NE(d.reason.find("a link needs 4 submaps a side in the free-space check, it had 5 and 3"),
            std::string::npos)
      << d.reason;
  EXPECT_FALSE(linker.SameComponent(0, TwoAgents::kPerAgent));
  d = linker.AddLoop(s.Loop(4, 4, Sim3d(), 3), check(5, 4));
  EXPECT_EQ(d.outcome, LinkOutcome::kLinked) << d.reason;
  EXPECT_EQ(d.clique, 3);
  EXPECT_TRUE(linker.SameComponent(0, TwoAgents::kPerAgent));

  TwoAgents k;
  ComponentLinker keyframes(o, &k.graph);
  keyframes.SetWorldNode(0);
  AddNodes(keyframes);
  EXPECT_EQ(keyframes.AddLoop(k.Loop(1, 1, Sim3d(), 1), check(2, 2)).outcome, LinkOutcome::kPending);
  d = keyframes.AddLoop(k.Loop(3, 2, Sim3d(), 2), check(2, 2));
  EXPECT_EQ(d.outcome, LinkOutcome::kLinked) << d.reason;
}

// Two agents' nodes in a linker whose world is agent_0's first submap.
struct LinkerOnTwoAgents {
  TwoAgents s;
  ComponentLinker linker;
  explicit LinkerOnTwoAgents(const ComponentLinkerOptions& o) : linker(o, &s.graph) {
    linker.SetWorldNode(0);
    AddNodes(linker);
  }
};

// A link held back for evidence is proposed again without a new loop: once
// its sides have more submaps than the free-space check compared (and
// decided then on what the check says), and at the end of the run on the
// views there are, without the minimum. While the sides have not grown it
// is not checked again.
TEST(ComponentLinker, AHeldBackLinkIsProposedAgainAsItsSidesGrowAndAtTheEnd) {
  ComponentLinkerOptions o;
  o.single_loop_min_views = 3;
  const auto check = [](int fixed, int moved, bool ok = true) { return ViewsCheck(fixed, moved, ok); };
  {
    LinkerOnTwoAgents l(o);
    TwoAgents& s = l.s;
    ComponentLinker& linker = l.linker;
    ASSERT_EQ(linker.AddLoop(s.Loop(1, 1, Sim3d(), 7), check(2, 5)).outcome, LinkOutcome::kPending);
    EXPECT_EQ(linker.NumDeferred(), 1);
    // Each side holds 6 submaps, more than the 2 compared: proposed again.
    const auto retried = linker.RetryDeferred(check(4, 4), /*final=*/false);
    ASSERT_EQ(retried.size(), 1u);
    EXPECT_EQ(retried[0].first, 7);
    EXPECT_EQ(retried[0].second.outcome, LinkOutcome::kLinked) << retried[0].second.reason;
    EXPECT_TRUE(linker.SameComponent(0, TwoAgents::kPerAgent));
    EXPECT_EQ(linker.NumDeferred(), 0);
    EXPECT_TRUE(linker.RetryDeferred(check(4, 4), false).empty());
  }
  {
    // Proposed again, the check refuses: the loop is out for good.
    LinkerOnTwoAgents l(o);
    TwoAgents& s = l.s;
    ComponentLinker& linker = l.linker;
    ASSERT_EQ(linker.AddLoop(s.Loop(1, 1, kLookAlike, 1), check(1, 1)).outcome, LinkOutcome::kPending);
    const auto retried = linker.RetryDeferred(check(6, 6, false), false);
    ASSERT_EQ(retried.size(), 1u);
    EXPECT_EQ(retried[0].second.outcome, LinkOutcome::kRefused);
    EXPECT_FALSE(linker.SameComponent(0, TwoAgents::kPerAgent));
    EXPECT_EQ(linker.NumDeferred(), 0);
    EXPECT_EQ(linker.NumPending(), 0);
    EXPECT_TRUE(linker.RetryDeferred(check(6, 6), true).empty());
  }
  {
    // Sides that cannot grow past what was compared: no retry until the end,
    // where the minimum no longer applies.
    o.single_loop_min_views = 10;
    LinkerOnTwoAgents l(o);
    TwoAgents& s = l.s;
    ComponentLinker& linker = l.linker;
    const int all = TwoAgents::kPerAgent;
    ASSERT_EQ(linker.AddLoop(s.Loop(1, 1, Sim3d(), 1), check(all, all)).outcome, LinkOutcome::kPending);
    EXPECT_TRUE(linker.RetryDeferred(check(all, all), false).empty());
    EXPECT_FALSE(linker.SameComponent(0, TwoAgents::kPerAgent));
    const auto retried = linker.RetryDeferred(check(all, all), /*final=*/true);
    ASSERT_EQ(retried.size(), 1u);
    EXPECT_EQ(retried[0].second.outcome, LinkOutcome::kLinked) << retried[0].second.reason;
    EXPECT_TRUE(linker.SameComponent(0, TwoAgents::kPerAgent));
  }
}

// --refused-link-retry K: the loops of a link the free-space check refused
// wait instead of being rejected for good, and the link is proposed again
// once its two sides together hold K submaps more than at the refusal (and
// after each further K while it is refused). Linked meanwhile by other
// loops, they wait as any loop of a linked pair. Off (0), they are out for
// good. B's submaps arrive one by one; the check is the retry's answer.
TEST(ComponentLinker, ARefusedLinkIsProposedAgainOnceItsSidesHaveGrown) {
  const auto check = [](bool ok) { return ViewsCheck(6, 6, ok); };
  struct Growing {
    TwoAgents s;
    ComponentLinker linker;
    int next = 0;
    Growing(const ComponentLinkerOptions& o, int b_submaps) : linker(o, &s.graph) {
      linker.SetWorldNode(0);
      Grow(TwoAgents::kPerAgent + b_submaps);
    }
    void Grow(int until) {
      for (; next < until; ++next)
        linker.AddNode(next, next == 0 || next == TwoAgents::kPerAgent ? -1 : next - 1);
    }
    // Two consistent true loops whose link the check refuses.
    void Refuse() {
      ASSERT_EQ(linker.AddLoop(s.Loop(1, 1, Sim3d(), 1), ViewsCheck(6, 6, false)).outcome, LinkOutcome::kPending);
      ASSERT_EQ(linker.AddLoop(s.Loop(3, 2, Sim3d(), 2), ViewsCheck(6, 6, false)).outcome, LinkOutcome::kRefused);
    }
  };
  ComponentLinkerOptions o;
  o.refused_retry_submaps = 2;
  {
    Growing g(o, 3);
    g.Refuse();
    EXPECT_EQ(g.linker.NumDeferred(), 1);
    EXPECT_EQ(g.linker.NumPending(), 0);  // the clique waits for the retry, outside PCM
    EXPECT_TRUE(g.linker.RetryDeferred(check(true), false).empty());
    g.Grow(TwoAgents::kPerAgent + 4);  // one submap more: not yet
    EXPECT_TRUE(g.linker.RetryDeferred(check(true), false).empty());
    g.Grow(TwoAgents::kPerAgent + 5);  // two more: proposed again, refused again
    auto retried = g.linker.RetryDeferred(check(false), false);
    ASSERT_EQ(retried.size(), 1u);
    EXPECT_EQ(retried[0].first, 2);
    EXPECT_TRUE(retried[0].second.after_refusal);
    EXPECT_EQ(retried[0].second.outcome, LinkOutcome::kRefused);
    EXPECT_EQ(retried[0].second.clique, 2);  // the whole clique faced the check again
    EXPECT_TRUE(g.linker.RetryDeferred(check(true), false).empty());
    g.Grow(TwoAgents::kPerAgent + 6);  // one more since the second refusal: not yet
    EXPECT_TRUE(g.linker.RetryDeferred(check(true), /*final=*/true).empty());
  }
  {
    Growing g(o, 3);
    g.Refuse();
    g.Grow(TwoAgents::kPerAgent + 5);
    const auto retried = g.linker.RetryDeferred(check(true), false);
    ASSERT_EQ(retried.size(), 1u);
    EXPECT_EQ(retried[0].second.outcome, LinkOutcome::kLinked) << retried[0].second.reason;
    EXPECT_EQ(retried[0].second.entered.size(), 2u);
    EXPECT_TRUE(g.linker.SameComponent(0, TwoAgents::kPerAgent));
    EXPECT_EQ(g.linker.NumDeferred(), 0);
  }
  {
    // Linked meanwhile by two later loops: the refused ones wait as loops of
    // the linked pair.
    Growing g(o, 6);
    g.Refuse();
    ASSERT_EQ(g.linker.AddLoop(g.s.Loop(4, 4, Sim3d(), 3), check(true)).outcome, LinkOutcome::kPending);
    ASSERT_EQ(g.linker.AddLoop(g.s.Loop(5, 5, Sim3d(), 4), check(true)).outcome, LinkOutcome::kLinked);
    EXPECT_TRUE(g.linker.RetryDeferred(check(true), false).empty());
    EXPECT_EQ(g.linker.NumDeferred(), 0);
    EXPECT_EQ(g.linker.NumPending(), 2);
  }
  {
    // Off: out for good, however the sides grow.
    Growing g(ComponentLinkerOptions{}, 3);
    g.Refuse();
    EXPECT_EQ(g.linker.NumDeferred(), 0);
    g.Grow(2 * TwoAgents::kPerAgent);
    EXPECT_TRUE(g.linker.RetryDeferred(check(true), true).empty());
    EXPECT_FALSE(g.linker.SameComponent(0, TwoAgents::kPerAgent));
  }
}

// --link-consensus: a link is checked, and made, where the loops of its
// clique together put the other side, not where the newest loop alone does.
// Three loops off by -1.5, -1 and +2.5 degrees (pairwise within PCM's 5):
// the newest is the worst of them.
TEST(ComponentLinker, ALinkIsCheckedWhereItsWholeCliquePutsTheOtherSide) {
  const std::vector<Sim3d> errors = {Pose(1.0, -1.5, Eigen::Vector3d(0.02, 0, 0)),
                                     Pose(1.0, -1.0, Eigen::Vector3d(-0.02, 0.01, 0)),
                                     Pose(1.03, 2.5, Eigen::Vector3d(0.05, -0.04, 0))};
  auto link = [&](bool consensus, Sim3d* checked) {
    TwoAgents s;
    ComponentLinkerOptions o;
    o.min_link_loops = 3;
    o.clique_consensus = consensus;
    ComponentLinker linker(o, &s.graph);
    linker.SetWorldNode(0);
    AddNodes(linker);
    auto capture = [&](int, int, const Sim3d& T, int, int) {
      *checked = T;
      return LinkCheck{};
    };
    for (int k = 0; k < 3; ++k) {
      const LinkDecision d = linker.AddLoop(s.Loop(k + 1, k + 1, errors[k], k + 1), capture);
      EXPECT_EQ(d.outcome, k < 2 ? LinkOutcome::kPending : LinkOutcome::kLinked) << d.reason;
    }
    // Placed where it was checked: B's node now sits at T times its old pose.
    const Sim3d placed = s.graph.WorldFromNode(TwoAgents::kPerAgent + 2);
    const Sim3d expected = *checked * s.b_frame_in_world.Inverse() * s.truth[TwoAgents::kPerAgent + 2];
    EXPECT_LT((placed.translation - expected.translation).norm(), 1e-6);
    EXPECT_LT(RotationAngle(placed.rotation, expected.rotation), 1e-6);
    return RotationAngle(checked->rotation, s.b_frame_in_world.rotation) * 180 / M_PI;
  };
  Sim3d newest, consensus;
  const double newest_deg = link(false, &newest), consensus_deg = link(true, &consensus);
  EXPECT_NEAR(newest_deg, 2.5, 0.01) << "off: the newest loop's hypothesis";
  // The fit is over the points each loop places (not a mean of rotations):
  // 0.9 degrees here.
  EXPECT_LT(consensus_deg, 0.5 * newest_deg) << "on: the clique's errors average out";
  const TwoAgents s;
  EXPECT_LT(std::abs(std::log(consensus.scale / s.b_frame_in_world.scale)), 0.015);
  EXPECT_NEAR(std::log(newest.scale / s.b_frame_in_world.scale), std::log(1.03), 1e-6);
}

// --single-loop-min-views: one loop links two components only when the
// free-space check compared enough submaps on each side; with fewer it waits
// for a second loop; a refused check refuses it as for two loops.
TEST(ComponentLinker, ASingleLoopLinksOnlyWithEnoughEvidence) {
  ComponentLinkerOptions o;
  o.single_loop_min_views = 3;
  const auto check = [](int fixed, int moved, bool ok = true) { return ViewsCheck(fixed, moved, ok); };
  {
    TwoAgents s;
    ComponentLinker linker(o, &s.graph);
    linker.SetWorldNode(0);
    AddNodes(linker);
    LinkDecision d = linker.AddLoop(s.Loop(1, 1, Sim3d(), 1), check(2, 5));
    EXPECT_EQ(d.outcome, LinkOutcome::kPending);
    EXPECT_NE(d.reason.find("needs 3 submaps a side"), std::string::npos) << d.reason;
    EXPECT_FALSE(linker.SameComponent(0, TwoAgents::kPerAgent));
    d = linker.AddLoop(s.Loop(3, 2, Sim3d(), 2), check(3, 3));
    EXPECT_EQ(d.outcome, LinkOutcome::kLinked) << d.reason;  // two loops now: the usual rule
  }
  {
    TwoAgents s;
    ComponentLinker linker(o, &s.graph);
    linker.SetWorldNode(0);
    AddNodes(linker);
    const LinkDecision d = linker.AddLoop(s.Loop(1, 1, Sim3d(), 1), check(3, 4));
    EXPECT_EQ(d.outcome, LinkOutcome::kLinked) << d.reason;
    EXPECT_EQ(d.clique, 1);
    EXPECT_TRUE(linker.SameComponent(0, TwoAgents::kPerAgent));
  }
  {
    TwoAgents s;
    ComponentLinker linker(o, &s.graph);
    linker.SetWorldNode(0);
    AddNodes(linker);
    const LinkDecision d = linker.AddLoop(s.Loop(1, 1, kLookAlike, 1), check(6, 6, false));
    EXPECT_EQ(d.outcome, LinkOutcome::kRefused);
    EXPECT_FALSE(linker.SameComponent(0, TwoAgents::kPerAgent));
  }
  {
    // Off (the default): one loop never links, whatever the evidence.
    TwoAgents s;
    ComponentLinker linker(ComponentLinkerOptions{}, &s.graph);
    linker.SetWorldNode(0);
    AddNodes(linker);
    EXPECT_EQ(linker.AddLoop(s.Loop(1, 1, Sim3d(), 1), check(16, 16)).outcome, LinkOutcome::kPending);
  }
}

// The agreement tolerance is max_translation_relative times the query
// submap's median depth in its component's units; the candidate side's scale
// does not belong there. B's submap units are 3x the world's: with the
// candidate's scale in the tolerance (the old server formula) two loops
// 0.6 depth apart would agree (tolerance 0.9); they must not (0.3).
TEST(ComponentLinker, AgreementToleranceUsesOnlyTheQuerySideScale) {
  TwoAgents s(/*b_units=*/3.0);
  ComponentLinker linker(ComponentLinkerOptions{}, &s.graph);
  linker.SetWorldNode(0);
  AddNodes(linker);
  const InterAgentLoop a = s.Loop(1, 1);
  EXPECT_NEAR(a.edge.target_from_source.scale, 3.0, 1e-9);
  EXPECT_TRUE(linker.Consistent(a, s.Loop(3, 2, Pose(1, 0, Eigen::Vector3d(0.2, 0, 0)))));
  EXPECT_FALSE(linker.Consistent(a, s.Loop(3, 2, Pose(1, 0, Eigen::Vector3d(0.6, 0, 0)))));
  EXPECT_FALSE(linker.Consistent(a, s.Loop(3, 2, Pose(1, 8, Eigen::Vector3d::Zero()))));
  EXPECT_FALSE(linker.Consistent(a, s.Loop(3, 2, Pose(1.2, 0, Eigen::Vector3d::Zero()))));
  // Symmetric, and the same read from the other side (B as the query).
  InterAgentLoop flipped = s.Loop(3, 2, Pose(1, 0, Eigen::Vector3d(0.6, 0, 0)));
  EXPECT_FALSE(linker.Consistent(flipped, a));
}

// A submap of one frame looking down +z at a wall 2 m away, its points on it.
Submap Wall(double depth = 2.0) {
  Submap s;
  SubmapFrame f;
  f.camera = PinholeCamera(40, 40, 15.5, 11.5, 32, 24);
  s.frames.push_back(f);
  DenseFrame d;
  d.camera = f.camera;
  d.depth = DepthImage(32, 24, 1, static_cast<float>(depth));
  s.dense.push_back(d);
  for (int v = 0; v < 24; v += 2)
    for (int u = 0; u < 32; u += 2)
      s.points.points.push_back(f.camera.Unproject(Eigen::Vector2d(u, v), depth).cast<float>());
  s.median_depth = depth;
  return s;
}

TEST(LinkValidator, RefusesALinkThatPutsPointsInFreeSpace) {
  const Submap wall = Wall();
  const LinkValidator v(LinkValidatorOptions{});
  const std::vector<LinkView> fixed{{&wall, Sim3d()}}, moved{{&wall, Sim3d()}};
  const LinkValidation same = v.Validate(fixed, moved, Sim3d(), Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero());
  EXPECT_TRUE(same.ok);
  EXPECT_GT(same.comparable, 100);
  EXPECT_DOUBLE_EQ(same.violation, 0.0);
  // Moved 1 m towards the fixed camera: its wall floats in what the fixed
  // camera saw as empty space.
  const Sim3d closer(1.0, Eigen::Quaterniond::Identity(), Eigen::Vector3d(0, 0, -1));
  const LinkValidation bad = v.Validate(fixed, moved, closer, Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero());
  EXPECT_FALSE(bad.ok);
  EXPECT_GT(bad.violation, 0.4);
  EXPECT_NE(bad.failure.find("contradict"), std::string::npos);
}

// --loop-views: a submap's other views (their coarse depth in its features)
// are views of the free-space check too. The moved wall sits 1 m in front of
// the fixed keyframe's wall: refused either way. With the keyframe's depth
// gone, only the other view (the same wall, seen from 0.5 m to the side)
// can refuse it, and does so only when the other views take part.
TEST(LinkValidator, OtherViewsOfASubmapTakePart) {
  Submap wall = Wall();
  const Submap moved_wall = Wall();
  KeyframeFeatures f;
  f.submap_from_cam = Rigid3d(Eigen::Quaterniond::Identity(), Eigen::Vector3d(0.5, 0, 0));
  KeyframeFeatures side = f;
  side.coarse_camera = wall.frames[0].camera;
  side.coarse_depth = DepthImage(32, 24, 1, 2.0f);
  f.other_views = {side};
  const Sim3d closer(1.0, Eigen::Quaterniond::Identity(), Eigen::Vector3d(0, 0, -1));
  const std::vector<LinkView> moved{{&moved_wall, Sim3d()}};
  LinkValidatorOptions on, off;
  on.use_other_views = true;
  const LinkValidation both = LinkValidator(on).Validate({{&wall, Sim3d(), &f}}, moved, closer, Eigen::Vector3d::Zero(),
                                                          Eigen::Vector3d::Zero());
  EXPECT_FALSE(both.ok);
  EXPECT_EQ(both.other_views, 1);
  wall.dense[0].depth = DepthImage();  // the keyframe's depth did not travel
  const LinkValidation only_other = LinkValidator(on).Validate({{&wall, Sim3d(), &f}}, moved, closer,
                                                                Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero());
  EXPECT_FALSE(only_other.ok);
  EXPECT_GT(only_other.violation, 0.2);
  const LinkValidation without = LinkValidator(off).Validate({{&wall, Sim3d(), &f}}, moved, closer,
                                                             Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero());
  EXPECT_EQ(without.other_views, 0);
  EXPECT_LT(without.violation, only_other.violation);
}

TEST(LinkValidator, CostIsBoundedByTheViewsNearestTheLoop) {
  const Submap wall = Wall();
  LinkValidatorOptions o;
  o.max_views = 4;
  const LinkValidator v(o);
  std::vector<LinkView> side;
  for (int i = 0; i < 40; ++i)
    side.push_back({&wall, Sim3d(1.0, Eigen::Quaterniond::Identity(), Eigen::Vector3d(5.0 * i, 0, 0))});
  const LinkValidation r = v.Validate(side, side, Sim3d(), Eigen::Vector3d(100, 0, 0), Eigen::Vector3d(100, 0, 0));
  EXPECT_EQ(r.views_fixed, 4);
  EXPECT_EQ(r.views_moved, 4);
  // Only views near x = 100 take part: each sees only its own wall (the
  // others lie 5 m or more to the side, outside its image).
  EXPECT_TRUE(r.ok);
  EXPECT_LE(r.comparable, 2 * 4 * 192);
}

// Twenty keyframes of the fixed side see the moved side's wall where it is;
// one more looked through that place at a wall 1 m farther. Pooled, the one
// view that contradicts is diluted below the pooled limit; per view it is
// refused, and with the per-view rule off (a view needs more comparable
// points than it has) the link passes.
TEST(LinkValidator, OneViewThatSawThroughTheLinkRefusesIt) {
  const Submap near = Wall(2.0), far = Wall(3.0);
  Submap dense = Wall(2.0);
  dense.points.points.clear();
  const PinholeCamera& cam = dense.frames[0].camera;
  for (int v = 0; v < 24; ++v)
    for (int u = 0; u < 32; ++u) dense.points.points.push_back(cam.Unproject(Eigen::Vector2d(u, v), 2.0).cast<float>());
  std::vector<LinkView> fixed(20, LinkView{&near, Sim3d()});
  fixed.push_back({&far, Sim3d()});
  const std::vector<LinkView> moved{{&dense, Sim3d()}};
  LinkValidatorOptions o;
  o.max_views = 32;
  const LinkValidation r = LinkValidator(o).Validate(fixed, moved, Sim3d(), Eigen::Vector3d::Zero(),
                                                     Eigen::Vector3d::Zero());
  EXPECT_LT(r.violation, o.max_violation);
  EXPECT_GT(r.violation, 0.0);
  EXPECT_DOUBLE_EQ(r.worst_view_violation, 1.0);
  EXPECT_FALSE(r.ok);
  EXPECT_NE(r.failure.find("one view"), std::string::npos) << r.failure;
  o.min_view_points = 32 * 24 + 1;
  const LinkValidation pooled = LinkValidator(o).Validate(fixed, moved, Sim3d(), Eigen::Vector3d::Zero(),
                                                          Eigen::Vector3d::Zero());
  EXPECT_TRUE(pooled.ok) << pooled.failure;
  EXPECT_DOUBLE_EQ(pooled.worst_view_violation, 0.0);
}

// A wall whose left half is confident and right; its right half, of low
// confidence, floats 0.8 m in front (what a 3R model does with a surface it
// sees poorly). Pooled, the right half contradicts the fixed wall; leaving out
// the points below the submap's median confidence keeps only the left half.
TEST(LinkValidator, LowConfidencePointsCanBeLeftOut) {
  const Submap wall = Wall();
  Submap poor = Wall();
  const PinholeCamera& cam = poor.frames[0].camera;
  poor.points.points.clear();
  for (int v = 0; v < 24; v += 2)
    for (int u = 0; u < 32; u += 2) {
      const bool right = u >= 16;
      poor.points.points.push_back(cam.Unproject(Eigen::Vector2d(u, v), right ? 1.2 : 2.0).cast<float>());
      poor.points.confidence.push_back(right ? 1.5f : 5.0f);
    }
  const std::vector<LinkView> fixed{{&wall, Sim3d()}}, moved{{&poor, Sim3d()}};
  LinkValidatorOptions o;
  const LinkValidation all = LinkValidator(o).Validate(fixed, moved, Sim3d(), Eigen::Vector3d::Zero(),
                                                      Eigen::Vector3d::Zero());
  EXPECT_FALSE(all.ok);
  EXPECT_GT(all.violation, 0.2);
  o.min_confidence_quantile = 0.5;
  const LinkValidation confident = LinkValidator(o).Validate(fixed, moved, Sim3d(), Eigen::Vector3d::Zero(),
                                                            Eigen::Vector3d::Zero());
  EXPECT_TRUE(confident.ok) << confident.violation;
  EXPECT_LT(confident.violation, 0.05);
  EXPECT_LT(confident.comparable, all.comparable);
  o.min_confidence_quantile = 1.0;
  EXPECT_THROW(LinkValidator{o}, Error);
}

// A wall (2 m) whose points in every `every`-th place float at 1.5 m, in
// front of what a view of the plain wall saw.
Submap WallWithFloaters(int every) {
  Submap s = Wall();
  const PinholeCamera& cam = s.frames[0].camera;
  s.points.points.clear();
  int i = 0;
  for (int v = 0; v < 24; v += 2)
    for (int u = 0; u < 32; u += 2, ++i)
      s.points.points.push_back(cam.Unproject(Eigen::Vector2d(u, v), i % every == 0 ? 1.5 : 2.0).cast<float>());
  return s;
}

// --free-space-self-margin: the fixed side is twenty views of the wall plus
// one drifted submap whose points all float 0.5 m in front of it (its own
// view saw the wall): the side contradicts itself at 20 / 420 = 4.8 %. The
// moved wall has 9 % floaters: 7.1 % pooled, refused by the absolute 5 %,
// linked under max(5 %, 3.5 % + 4.8 %). A side that agrees with itself
// keeps the absolute limit, and a moved wall with 17 % floaters is refused
// either way.
TEST(LinkValidator, ASideThatContradictsItselfRaisesThePooledLimit) {
  const Submap wall = Wall(), drifted = WallWithFloaters(1), moved_wall = WallWithFloaters(11),
               worse = WallWithFloaters(6);
  const std::vector<Submap> walls(20, wall);  // twenty submaps (a side's own view is its submap's)
  std::vector<LinkView> clean;
  for (const Submap& w : walls) clean.push_back({&w, Sim3d()});
  std::vector<LinkView> bent = clean;
  bent.push_back({&drifted, Sim3d()});
  const std::vector<LinkView> moved{{&moved_wall, Sim3d()}}, moved_worse{{&worse, Sim3d()}};
  LinkValidatorOptions absolute;
  absolute.max_views = 32;
  LinkValidatorOptions relative = absolute;
  relative.self_margin = 0.035;
  const Eigen::Vector3d o = Eigen::Vector3d::Zero();
  const LinkValidation before = LinkValidator(absolute).Validate(bent, moved, Sim3d(), o, o);
  EXPECT_FALSE(before.ok);
  EXPECT_NEAR(before.violation, (21.0 * 18 + 192) / 8064.0, 1e-9);
  EXPECT_DOUBLE_EQ(before.self_violation, -1);
  const LinkValidation after = LinkValidator(relative).Validate(bent, moved, Sim3d(), o, o);
  EXPECT_NEAR(after.self_violation, 20.0 / 420.0, 1e-9);
  EXPECT_NEAR(after.pooled_limit, 0.035 + 20.0 / 420.0, 1e-9);
  EXPECT_DOUBLE_EQ(after.violation, before.violation);
  EXPECT_TRUE(after.ok) << after.failure;
  const LinkValidation worse_bent = LinkValidator(relative).Validate(bent, moved_worse, Sim3d(), o, o);
  EXPECT_FALSE(worse_bent.ok);
  EXPECT_NE(worse_bent.failure.find("the sides contradict themselves at 4.8%"), std::string::npos)
      << worse_bent.failure;
  const LinkValidation worse_clean = LinkValidator(relative).Validate(clean, moved_worse, Sim3d(), o, o);
  EXPECT_DOUBLE_EQ(worse_clean.self_violation, 0.0);
  EXPECT_DOUBLE_EQ(worse_clean.pooled_limit, 0.05);
  EXPECT_FALSE(worse_clean.ok);
  relative.self_margin = 1.0;
  EXPECT_THROW(LinkValidator{relative}, Error);
}

}  // namespace
}  // namespace magist3r
