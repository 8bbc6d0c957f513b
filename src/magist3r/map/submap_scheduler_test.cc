#include "magist3r/map/submap_scheduler.h"

#include <chrono>
#include <filesystem>
#include <fstream>
#include <thread>

#include <gtest/gtest.h>

#include "magist3r/util/check.h"

namespace magist3r {
namespace {

SubmapMessage Message(const std::string& agent, int id) {
  SubmapMessage m;
  m.agent = agent;
  m.submap.agent = agent;
  m.submap.id = id;
  return m;
}

std::string Entry(const ScheduleEntry& e) {
  return e.agent + "#" + std::to_string(e.submap) + ":" + ServeReasonName(e.reason);
}

std::vector<std::string> Drain(SubmapScheduler& s, int n) {
  std::vector<std::string> out;
  for (int i = 0; i < n; ++i) {
    auto next = s.Next();
    EXPECT_TRUE(next.has_value());
    if (!next) break;
    EXPECT_EQ(next->first.agent, next->second.agent);
    EXPECT_EQ(next->first.submap.id, next->second.submap);
    EXPECT_EQ(next->second.clock, static_cast<std::int64_t>(i));
    out.push_back(Entry(next->second));
  }
  return out;
}

TEST(SubmapScheduler, AgentsAdvanceTogetherWhateverOrderTheySentIn) {
  SchedulerOptions o;
  o.max_wait_seconds = -1;  // lock-step
  o.inbox_capacity = 0;
  SubmapScheduler s(o);
  s.Register("a");
  s.Register("b");
  for (int i = 0; i < 3; ++i) s.Push(Message("b", i));  // b first, all of it
  for (int i = 0; i < 3; ++i) s.Push(Message("a", i));
  s.FinishAgent("a");
  s.FinishAgent("b");
  EXPECT_EQ(Drain(s, 6), (std::vector<std::string>{"a#0:turn", "b#0:turn", "a#1:turn", "b#1:turn",
                                                    "a#2:turn", "b#2:turn"}));
  s.Close();
  EXPECT_FALSE(s.Next().has_value());
  EXPECT_EQ(s.log().size(), 6u);
}

TEST(SubmapScheduler, ASilentAgentCostsOneWaitNotOnePerSubmap) {
  SchedulerOptions o;
  o.max_wait_seconds = 0.05;
  SubmapScheduler s(o);
  s.Register("a");
  s.Register("silent");
  for (int i = 0; i < 5; ++i) s.Push(Message("a", i));
  // a#0 is a's turn; then "silent" (0 served) has the turn and sends
  // nothing: one wait, then a is served and "silent" loses its turn.
  EXPECT_EQ(Drain(s, 5), (std::vector<std::string>{"a#0:turn", "a#1:timeout", "a#2:turn", "a#3:turn",
                                                   "a#4:turn"}));
  // When it speaks again it has the turn back (fewest served).
  s.Push(Message("a", 5));
  s.Push(Message("silent", 0));
  const auto next = s.Next();
  ASSERT_TRUE(next.has_value());
  EXPECT_EQ(Entry(next->second), "silent#0:turn");
  s.Close();
}

TEST(SubmapScheduler, LockStepWaitsForTheAgentWhoseTurnItIs) {
  SchedulerOptions o;
  o.max_wait_seconds = -1;
  o.inbox_capacity = 0;
  SubmapScheduler s(o);
  s.Register("a");
  s.Register("b");
  s.Push(Message("a", 0));
  s.Push(Message("a", 1));
  std::vector<std::string> served;
  std::thread server([&] {
    for (auto next = s.Next(); next; next = s.Next()) served.push_back(Entry(next->second));
  });
  std::this_thread::sleep_for(std::chrono::milliseconds(100));
  s.Push(Message("b", 0));  // only now may a#1 follow
  s.FinishAgent("a");
  s.FinishAgent("b");
  s.Close();
  server.join();
  // a#1 never comes before b#0, however long b takes (the reasons of the
  // last two depend on whether Close came first).
  ASSERT_EQ(served.size(), 3u);
  EXPECT_EQ(served[0], "a#0:turn");
  EXPECT_EQ(served[1].substr(0, 3), "b#0");
  EXPECT_EQ(served[2].substr(0, 3), "a#1");
}

TEST(SubmapScheduler, OneThreadRunningTheAgentsInTurnCannotDeadlockOnAFullInbox) {
  // The agents run one after the other in one thread (--threads 1) and the
  // inbox holds 2: a waits on the server, which would wait for b's turn.
  SchedulerOptions o;
  o.max_wait_seconds = -1;
  o.inbox_capacity = 2;
  SubmapScheduler s(o);
  s.Register("a");
  s.Register("b");
  std::vector<std::string> served;
  std::thread server([&] {
    // The server starts once a push is blocked: a server thread that serves
    // each push before the next one never lets the inbox stay full (a race
    // a loaded machine once lost), and the situation under test never arises.
    for (int i = 0; i < 10000 && s.blocked_pushes() == 0; ++i)
      std::this_thread::sleep_for(std::chrono::milliseconds(1));
    for (auto next = s.Next(); next; next = s.Next()) served.push_back(Entry(next->second));
  });
  for (const std::string agent : {"a", "b"}) {
    for (int i = 0; i < 6; ++i) s.Push(Message(agent, i));
    s.FinishAgent(agent);
  }
  s.Close();
  server.join();
  // Everything is served, each agent's submaps in order (where b's first
  // lands among a's last depends on timing: the log records it).
  ASSERT_EQ(served.size(), 12u);
  int full = 0, next_a = 0, next_b = 0;
  for (int i = 0; i < 12; ++i) {
    int& next = served[i][0] == 'a' ? next_a : next_b;
    EXPECT_EQ(served[i].substr(2, 1), std::to_string(next)) << served[i];
    next++;
    full += served[i].find(":full") != std::string::npos;
  }
  EXPECT_GT(full, 0);
  EXPECT_GT(s.blocked_pushes(), 0);
}

TEST(SubmapScheduler, TryPushRefusesWhenTheInboxIsFullAndTakesNothing) {
  SchedulerOptions o;
  o.inbox_capacity = 2;
  SubmapScheduler s(o);
  s.Register("a");
  SubmapMessage m0 = Message("a", 0), m1 = Message("a", 1), m2 = Message("a", 2);
  EXPECT_TRUE(s.TryPush(m0));
  EXPECT_TRUE(s.TryPush(m1));
  EXPECT_FALSE(s.TryPush(m2));
  EXPECT_EQ(m2.submap.id, 2);  // still the caller's, to send again
  ASSERT_TRUE(s.Next().has_value());
  EXPECT_TRUE(s.TryPush(m2));
  s.Close();
}

TEST(SubmapScheduler, ReplayServesTheLoggedOrder) {
  SchedulerOptions o;
  o.replay = {{"b", 0}, {"b", 1}, {"a", 0}};
  o.inbox_capacity = 1;  // ignored while replaying (it could deadlock)
  SubmapScheduler s(o);
  s.Register("a");
  s.Register("b");
  s.Push(Message("a", 0));
  s.Push(Message("a", 1));
  s.Push(Message("b", 0));
  s.Push(Message("b", 1));
  s.FinishAgent("a");
  s.FinishAgent("b");
  // The logged order first, then the rule for what the log did not cover.
  EXPECT_EQ(Drain(s, 4), (std::vector<std::string>{"b#0:replay", "b#1:replay", "a#0:replay", "a#1:turn"}));
  s.Close();
}

TEST(SubmapScheduler, AReplayThatCannotBeFollowedIsAnError) {
  SchedulerOptions o;
  o.replay = {{"a", 0}, {"a", 1}};
  SubmapScheduler s(o);
  s.Register("a");
  s.Push(Message("a", 0));
  s.FinishAgent("a");
  ASSERT_TRUE(s.Next().has_value());
  try {
    s.Next();
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("expects submap 1 of agent 'a'"), std::string::npos) << e.what();
  }
}

TEST(SubmapScheduler, BadMessagesAndOptionsAreRefusedNamingWhatIsWrong) {
  SchedulerOptions o;
  SubmapScheduler s(o);
  s.Register("a");
  auto error_of = [&](SubmapMessage m) -> std::string {
    try {
      s.Push(std::move(m));
    } catch (const Error& e) {
      return e.what();
    }
    return "";
  };
  EXPECT_NE(error_of(Message("nobody", 0)).find("unregistered agent 'nobody'"), std::string::npos);
  EXPECT_NE(error_of(Message("a", 1)).find("(out of order)"), std::string::npos);
  s.Push(Message("a", 0));
  EXPECT_NE(error_of(Message("a", 0)).find("(a duplicate)"), std::string::npos);
  s.FinishAgent("a");
  EXPECT_NE(error_of(Message("a", 1)).find("after the agent finished"), std::string::npos);
  EXPECT_THROW(s.Register("a"), Error);
  EXPECT_EQ(s.log().size(), 0u);
  ASSERT_TRUE(s.Next().has_value());  // what was accepted is still there

  SchedulerOptions bad;
  bad.inbox_capacity = -1;
  try {
    bad.Check();
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("inbox_capacity"), std::string::npos);
  }
  s.Close();
}

TEST(SubmapScheduler, ReadsTheOrderOfARunAndNamesTheFileWhenItCannot) {
  const std::filesystem::path dir = std::filesystem::temp_directory_path() / "magist3r_serve_order_test";
  std::filesystem::create_directories(dir);
  {
    std::ofstream f(dir / "run.json");
    f << R"({"server": {"order": [["a", 0, "turn"], ["b", 0, "timeout"], ["a", 1, "turn"]]}})";
  }
  const auto order = ReadServeOrder(dir.string());
  EXPECT_EQ(order, (std::vector<std::pair<std::string, int>>{{"a", 0}, {"b", 0}, {"a", 1}}));
  {
    std::ofstream f(dir / "bad.json");
    f << R"({"server": {"order": [["a", -1]]}})";
  }
  try {
    ReadServeOrder((dir / "bad.json").string());
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("bad.json"), std::string::npos);
    EXPECT_NE(std::string(e.what()).find("server.order[0]"), std::string::npos);
  }
  EXPECT_THROW(ReadServeOrder((dir / "missing.json").string()), Error);
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace magist3r
