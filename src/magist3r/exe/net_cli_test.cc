// `magist3r server` and `magist3r agent` as the processes a user starts:
// two agents, and the server and one agent killed with SIGKILL mid-run, then
// started again (the server on its store); three agent processes against
// one `magist3r run`; and the bad input of both commands.
#include <signal.h>

#include <regex>
#include <thread>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "magist3r/exe/cli_test_util.h"
#include "magist3r/io/trajectory.h"
#include "magist3r/net/magist3r.pb.h"
#include "magist3r/store/map_store.h"

namespace magist3r::clitest {
namespace {

int SumOf(const std::string& text, const std::string& pattern) {
  int sum = 0;
  const std::regex re(pattern);
  for (auto it = std::sregex_iterator(text.begin(), text.end(), re); it != std::sregex_iterator(); ++it)
    sum += std::stoi((*it)[1].str());
  return sum;
}

TEST(NetworkCli, AServerKilledMidRunTakesUpItsStoreAndTheAgentsFinish) {
  Scratch dir("net_kill");
  const CliResult sim = RunMagist3r({"simulate", "--rooms", "2", "--agents", "2", "--frames", "240", "--width", "160",
                                     "--height", "90", "--view-overlap", "0.4", "--seed", "5", "--quiet", "--out",
                                     dir / "scene"});
  ASSERT_EQ(sim.code, 0) << sim.output;
  const std::string store = dir / "map.db", port_file = dir / "port";
  auto server = std::make_unique<BackgroundMagist3r>(
      std::vector<std::string>{"server", "--listen", "127.0.0.1:0", "--port-file", port_file, "--store", store, "--out",
                               dir / "out", "--agents", "2", "--world-agent", "agent_0", "--loop-views", "3", "--quiet"},
      dir / "server1.log");
  ASSERT_TRUE(WaitForFile(port_file, 60)) << ReadFile(dir / "server1.log");
  const std::string port = ReadPortFile(port_file);
  std::vector<std::unique_ptr<BackgroundMagist3r>> agents;
  for (const char* name : {"agent_0", "agent_1"})
    agents.push_back(std::make_unique<BackgroundMagist3r>(
        std::vector<std::string>{"agent", "--server", "127.0.0.1:" + port, "--dataset", dir / "scene", "--agent", name,
                                 "--stride", "2", "--width", "96", "--retry-for", "90", "--deadline", "20", "--quiet"},
        dir / (std::string(name) + ".log")));
  // Kill the server once it has acknowledged a few submaps.
  // Kill once the server holds a few submaps, one of them agent_1's (so that
  // agent_1, killed too, has something to resume after).
  std::int64_t durable = 0;
  {
    MapStore peek(store);  // one connection: each look is one read
    for (int i = 0; i < 6000 && (durable < 3 || peek.NumSubmaps("agent_1") < 1); ++i) {
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
      durable = peek.TotalSubmaps();
    }
  }
  ASSERT_GE(durable, 3) << ReadFile(dir / "server1.log");
  server->Kill(SIGKILL);
  EXPECT_EQ(server->Wait(30), 128 + SIGKILL);
  // agent_1 dies too; started again, it resumes after the submaps the server holds.
  agents[1]->Kill(SIGKILL);
  EXPECT_EQ(agents[1]->Wait(30), 128 + SIGKILL);
  std::this_thread::sleep_for(std::chrono::milliseconds(500));  // the agents meet a dead server
  server = std::make_unique<BackgroundMagist3r>(
      std::vector<std::string>{"server", "--listen", "127.0.0.1:" + port, "--store", store, "--out", dir / "out",
                               "--agents", "2", "--loop-views", "3", "--quiet"},
      dir / "server2.log");
  agents[1] = std::make_unique<BackgroundMagist3r>(
      std::vector<std::string>{"agent", "--server", "127.0.0.1:" + port, "--dataset", dir / "scene", "--agent",
                               "agent_1", "--stride", "2", "--width", "96", "--retry-for", "90", "--deadline", "20",
                               "--quiet"},
      dir / "agent_1.log");
  for (auto& a : agents) EXPECT_EQ(a->Wait(300), 0) << ReadFile(dir / "agent_0.log") << ReadFile(dir / "agent_1.log");
  ASSERT_EQ(server->Wait(120), 0) << ReadFile(dir / "server2.log");
  const std::string log2 = ReadFile(dir / "server2.log");
  EXPECT_NE(log2.find("taken up again"), std::string::npos) << log2;
  const std::string agent_logs = ReadFile(dir / "agent_0.log") + ReadFile(dir / "agent_1.log");
  const int made = SumOf(agent_logs, R"(frames, (\d+) submaps:)");
  const auto run = nlohmann::json::parse(ReadFile(dir / "out/run.json"));
  // The restarted server took over mid-run: it read some of the submaps back
  // from the store and received the rest from the agents (which waited for
  // it: their calls wait for the server to be ready, or retry).
  EXPECT_GE(run["options"]["recovered_submaps"].get<int>(), 3);
  EXPECT_LT(run["options"]["recovered_submaps"].get<int>(), made) << "the agents were done before the kill";
  EXPECT_GT(run["options"]["accepted_submaps"].get<int>(), 0);
  EXPECT_GT(SumOf(ReadFile(dir / "agent_1.log"), R"((\d+) already on the server)"), 0) << ReadFile(dir / "agent_1.log");
  // Every submap the agents made is in the final map, once.
  EXPECT_EQ(run["server"]["submaps"].get<int>(), made) << run["server"].dump();
  EXPECT_EQ(run["agents"]["agent_0"]["submaps"].get<int>() + run["agents"]["agent_1"]["submaps"].get<int>(), made);
  EXPECT_TRUE(std::filesystem::exists(dir / "out/global.ply"));
  // --world-agent: agent_0 defines the world frame whoever connects first.
  EXPECT_TRUE(run["agents"]["agent_0"]["in_world"].get<bool>());
  EXPECT_TRUE(std::filesystem::exists(dir / "out/agent_0.tum"));
  // --loop-views 3 reached the agents in the hello: every stored message
  // holds the features of its window's other views (the first submap of an
  // agent has no earlier window to share a frame with, but still its last
  // frame), and they came back from the store after the restart.
  int stored = 0, with_views = 0;
  {
    MapStore s(store);
    s.ForEachSubmap([&](const std::string&, int, const std::string& bytes) {
      v1::SubmitRequest r;
      ASSERT_TRUE(r.ParseFromString(bytes));
      ++stored;
      with_views += r.features().other_views_size() >= 1;
    });
  }
  EXPECT_EQ(stored, made);
  EXPECT_EQ(with_views, stored);
  EXPECT_EQ(run["options"]["loop_views"], 3);
  ASSERT_TRUE(run["server"]["window_ends"].is_object()) << run["server"].dump();
  for (const auto& l : run["server"]["loops"]) EXPECT_EQ(l["views"].size(), 2u) << l.dump();
}

TEST(NetworkCli, BadOptionsAndBadPeersAreNamed) {
  Scratch dir("net_bad");
  WriteFile(dir / "not_a_db", "plain text, not a map store: plain text, not a map store: plain text\n");
  WriteFile(dir / "token", "right-token\n");
  WriteFile(dir / "wrong_token", "wrong-token\n");
  WriteFile(dir / "empty", "");
  struct Row {
    std::vector<std::string> args;
    std::string expect;
  };
  const std::vector<Row> rows = {
      {{"server", "--store", dir / "not_a_db", "--out", dir / "o1"}, "--store " + dir / "not_a_db"},
      {{"server", "--store", dir / "a.db", "--out", dir / "o2", "--merge", "magma"}, "--merge magma"},
      {{"server", "--store", dir / "b.db", "--out", dir / "o3", "--token-file", dir / "missing"}, "--token-file"},
      {{"server", "--store", dir / "c.db", "--out", dir / "o4", "--token-file", dir / "empty"}, "is empty"},
      {{"server", "--store", dir / "d.db", "--out", dir / "o5", "--listen", "256.1.1.1:1"}, "--listen 256.1.1.1:1"},
      {{"server", "--store", dir / "e.db", "--out", dir / "o6", "--tls-cert", dir / "token"}, "--tls-key"},
      {{"server", "--store", dir / "f.db", "--out", dir / "o7", "--listen", "0.0.0.0:0"}, "needs --token-file"},
      {{"agent", "--server", "localhost", "--dataset", dir / "x", "--agent", "a"}, "--server"},
      {{"agent", "--server", "localhost:1", "--dataset", dir / "x", "--agent", "a/b"}, "--agent"},
      {{"agent", "--server", "localhost:1", "--dataset", dir / "x", "--agent", "a", "--deadline", "0"}, "--deadline"},
  };
  for (const Row& row : rows) {
    const CliResult r = RunMagist3r(row.args, 60);
    EXPECT_NE(r.code, 0) << r.output;
    EXPECT_NE(r.output.find(row.expect), std::string::npos) << "expected '" << row.expect << "' in: " << r.output;
    EXPECT_EQ(r.output.find("terminate called"), std::string::npos) << r.output;
  }
  // A running server with a token: an agent without it, or with the wrong one, is refused by name.
  CopyTinyScene(dir / "scene");
  BackgroundMagist3r server({"server", "--listen", "127.0.0.1:0", "--port-file", dir / "port", "--store", dir / "t.db",
                             "--out", dir / "out", "--token-file", dir / "token", "--quiet"},
                            dir / "server.log");
  ASSERT_TRUE(WaitForFile(dir / "port", 60)) << ReadFile(dir / "server.log");
  const std::string port = ReadPortFile(dir / "port");
  for (const std::string& token : {std::string(), dir / "wrong_token"}) {
    std::vector<std::string> args = {"agent", "--server", "127.0.0.1:" + port, "--dataset", dir / "scene",
                                     "--agent", "agent_0", "--quiet"};
    if (!token.empty()) {
      args.push_back("--token-file");
      args.push_back(token);
    }
    const CliResult r = RunMagist3r(args, 60);
    EXPECT_NE(r.code, 0) << r.output;
    EXPECT_NE(r.output.find("refused Hello of agent 'agent_0': missing or wrong token"), std::string::npos) << r.output;
  }
  // magist3r status: the refused calls so far, with the token; without it, refused by name.
  const CliResult status = RunMagist3r({"status", "--server", "127.0.0.1:" + port, "--token-file", dir / "token"}, 60);
  EXPECT_EQ(status.code, 0) << status.output;
  EXPECT_NE(status.output.find("refused calls"), std::string::npos) << status.output;
  EXPECT_EQ(status.output.find(" 0 refused calls"), std::string::npos) << status.output;
  const CliResult no_token = RunMagist3r({"status", "--server", "127.0.0.1:" + port}, 60);
  EXPECT_NE(no_token.code, 0);
  EXPECT_NE(no_token.output.find("missing or wrong token"), std::string::npos) << no_token.output;
  const CliResult nobody_there = RunMagist3r({"status", "--server", "127.0.0.1:1", "--deadline", "1"}, 60);
  EXPECT_NE(nobody_there.code, 0);
  EXPECT_NE(nobody_there.output.find("no map server answers there"), std::string::npos) << nobody_there.output;
  const CliResult r = RunMagist3r({"agent", "--server", "127.0.0.1:" + port, "--dataset", dir / "scene", "--agent",
                                   "nobody", "--token-file", dir / "token", "--quiet"},
                                  60);
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.output.find("nobody"), std::string::npos) << r.output;
  // SIGTERM: the server stops cleanly and says which agents did not finish (none connected here).
  server.Kill(SIGTERM);
  EXPECT_EQ(server.Wait(60), 0) << ReadFile(dir / "server.log");
}

// Two run folders hold the same map: the same agents linked, the same
// trajectory files, each to 1e-6 m (the TUM files' precision here), the same
// verified and accepted loops. At least `linked` agents must be in the world
// frame for the comparison to mean something.
void ExpectTheSameRun(const std::string& one, const std::string& net, int linked_at_least) {
  const nlohmann::json a = nlohmann::json::parse(ReadFile(one + "/run.json"));
  const nlohmann::json b = nlohmann::json::parse(ReadFile(net + "/run.json"));
  int linked = 0;
  for (const auto& [name, agent] : a["agents"].items()) {
    EXPECT_EQ(agent["in_world"], b["agents"][name]["in_world"]) << name;
    ASSERT_EQ(agent["files"], b["agents"][name]["files"]) << name;
    linked += agent.value("in_world", false);
    // Every trajectory: in the world frame, and the parts never linked to it.
    for (const auto& file : agent["files"]) {
      const std::string f = file.get<std::string>();
      if (f.size() < 4 || f.substr(f.size() - 4) != ".tum") continue;
      const Trajectory ta = ReadTumTrajectory(one + "/" + f);
      const Trajectory tb = ReadTumTrajectory(net + "/" + f);
      ASSERT_EQ(ta.size(), tb.size()) << f;
      double worst = 0;
      for (std::size_t i = 0; i < ta.size(); ++i)
        worst = std::max(worst, (ta[i].world_from_cam.translation - tb[i].world_from_cam.translation).norm());
      EXPECT_LT(worst, 1e-6) << f << ": the network run's trajectory differs by " << worst << " m";
    }
  }
  EXPECT_GE(linked, linked_at_least) << "the scene must link agents for the comparison to mean something";
  for (const char* key : {"verified", "accepted_inter_agent", "submaps", "joint_windows", "magma_merges"})
    EXPECT_EQ(a["server"][key], b["server"][key]) << key;
}

// A server and three agent processes on loopback give the map of one
// `magist3r run` on the same scene and options: registered in the same order
// (--agent-order) and served in lock-step (--server-max-wait -1), the order
// of the submaps is the same, so the trajectories agree to the precision of
// the TUM files (1e-6 m here). The agents send float points
// (--point-precision 32): quantised ones move the map by up to a millimetre
// (MapService.QuantisedPointsMoveTheMapByLessThanAMillimetre).
TEST(NetworkCli, ThreeAgentProcessesGiveTheMapOfOneRun) {
  Scratch dir("net_three");
  const CliResult sim = SimulateMeetingScene(dir / "scene", 2, 3, 160);
  ASSERT_EQ(sim.code, 0) << sim.output;
  const std::vector<std::string> source = {"--sim-preset", "mild", "--stride", "2", "--width", "256"};
  std::vector<std::string> run = {"run", "--dataset", dir / "scene", "--out", dir / "one", "--no-eval",
                                  "--server-max-wait", "-1", "--quiet"};
  run.insert(run.end(), source.begin(), source.end());
  const CliResult one = RunMagist3r(run, 300);
  ASSERT_EQ(one.code, 0) << one.output;
  BackgroundMagist3r server({"server", "--listen", "127.0.0.1:0", "--port-file", dir / "port", "--store", dir / "m.db",
                             "--out", dir / "net", "--agents", "3", "--agent-order", "agent_0,agent_1,agent_2",
                             "--server-max-wait", "-1", "--quiet"},
                            dir / "server.log");
  ASSERT_TRUE(WaitForFile(dir / "port", 60)) << ReadFile(dir / "server.log");
  std::vector<std::unique_ptr<BackgroundMagist3r>> agents;
  for (const char* name : {"agent_2", "agent_1", "agent_0"}) {  // in the wrong order on purpose
    std::vector<std::string> a = {"agent", "--server", "127.0.0.1:" + ReadPortFile(dir / "port"), "--dataset",
                                  dir / "scene", "--agent", name, "--point-precision", "32", "--quiet"};
    a.insert(a.end(), source.begin(), source.end());
    agents.push_back(std::make_unique<BackgroundMagist3r>(a, dir / (std::string(name) + ".log")));
  }
  for (auto& a : agents) EXPECT_EQ(a->Wait(300), 0);
  ASSERT_EQ(server.Wait(300), 0) << ReadFile(dir / "server.log");
  ExpectTheSameRun(dir / "one", dir / "net", 2);
}

// A server that retrieves with SALAD: each agent computes the descriptor of
// its keyframes on its side with the same weights (the dev weights of the
// parity vectors here); an agent without them is told which option it lacks.
TEST(NetworkCli, AgentsComputeSaladForAServerThatRetrievesWithIt) {
  Scratch dir("net_salad");
  CopyTinyScene(dir / "scene");
  const std::string data = std::string(MAGIST3R_SOURCE_DIR) + "/data/salad/parity/";
  BackgroundMagist3r server({"server", "--listen", "127.0.0.1:0", "--port-file", dir / "port", "--store", dir / "m.db",
                             "--out", dir / "out", "--agents", "1", "--descriptor", "salad", "--salad-weights",
                             data + "dev.safetensors", "--salad-config", data + "dev.json", "--quiet"},
                            dir / "server.log");
  ASSERT_TRUE(WaitForFile(dir / "port", 60)) << ReadFile(dir / "server.log");
  const std::string address = "127.0.0.1:" + ReadPortFile(dir / "port");
  const std::vector<std::string> fast = {"--stride", "1", "--window", "6", "--overlap", "2", "--width", "64", "--quiet"};
  std::vector<std::string> bare = {"agent", "--server", address, "--dataset", dir / "scene", "--agent", "agent_0"};
  bare.insert(bare.end(), fast.begin(), fast.end());
  const CliResult without = RunMagist3r(bare, 120);
  EXPECT_NE(without.code, 0);
  EXPECT_NE(without.output.find("--salad-weights"), std::string::npos) << without.output;
  std::vector<std::string> with = bare;
  for (const std::string& x : std::vector<std::string>{"--salad-weights", data + "dev.safetensors", "--salad-config", data + "dev.json"})
    with.push_back(x);
  const CliResult agent = RunMagist3r(with, 300);
  ASSERT_EQ(agent.code, 0) << agent.output;
  ASSERT_EQ(server.Wait(120), 0) << ReadFile(dir / "server.log");
  const nlohmann::json run = nlohmann::json::parse(ReadFile(dir / "out/run.json"));
  EXPECT_EQ(run["options"]["descriptor"], "salad");
  EXPECT_GT(run["server"]["submaps"].get<int>(), 1);
}

// The joint merge over the network: the server predicts both agents' frames
// of each verified loop with its own source, asking the agents for the
// frames on demand (they serve them until the server ends). The map is the
// one of `magist3r run --merge joint`, which reads the same frames from the
// dataset.
// The same with MAGMA (magma-tiny at random weights, the dev backbones): the
// server runs MAGMA and its backbones on frames it asks the agents for, and
// every registration comes out as in one process.
void ExpectAFramesOnDemandMergeAsInOneRun(const std::string& name, const std::vector<std::string>& merge, int linked) {
  Scratch dir(name);
  const CliResult sim = SimulateMeetingScene(dir / "scene", 1, 2, 200);
  ASSERT_EQ(sim.code, 0) << sim.output;
  const std::vector<std::string> source = {"--sim-preset", "mild", "--width", "256"};
  std::vector<std::string> run = {"run", "--dataset", dir / "scene", "--out", dir / "one", "--no-eval", "--stride", "2",
                                  "--server-max-wait", "-1", "--quiet"};
  run.insert(run.end(), source.begin(), source.end());
  run.insert(run.end(), merge.begin(), merge.end());
  const CliResult one = RunMagist3r(run, 300);
  ASSERT_EQ(one.code, 0) << one.output;
  std::vector<std::string> server_args = {"server", "--listen", "127.0.0.1:0", "--port-file", dir / "port", "--store",
                                          dir / "m.db", "--out", dir / "net", "--agents", "2", "--agent-order",
                                          "agent_0,agent_1", "--server-max-wait", "-1", "--quiet"};
  server_args.insert(server_args.end(), source.begin(), source.end());
  server_args.insert(server_args.end(), merge.begin(), merge.end());
  BackgroundMagist3r server(server_args, dir / "server.log");
  ASSERT_TRUE(WaitForFile(dir / "port", 60)) << ReadFile(dir / "server.log");
  std::vector<std::unique_ptr<BackgroundMagist3r>> agents;
  for (const char* agent : {"agent_1", "agent_0"}) {
    std::vector<std::string> a = {"agent", "--server", "127.0.0.1:" + ReadPortFile(dir / "port"), "--dataset",
                                  dir / "scene", "--agent", agent, "--stride", "2", "--linger", "120",
                                  "--point-precision", "32"};
    a.insert(a.end(), source.begin(), source.end());
    agents.push_back(std::make_unique<BackgroundMagist3r>(a, dir / (std::string(agent) + ".log")));
  }
  for (auto& a : agents) EXPECT_EQ(a->Wait(300), 0);
  ASSERT_EQ(server.Wait(300), 0) << ReadFile(dir / "server.log");
  ExpectTheSameRun(dir / "one", dir / "net", linked);
  const nlohmann::json net = nlohmann::json::parse(ReadFile(dir / "net/run.json"));
  EXPECT_GT(net["server"]["joint_windows"].get<int>() + net["server"]["magma_merges"].get<int>(), 0);
  // Each agent served frames on demand, and ended when the server did.
  std::int64_t served = 0;
  for (const char* agent : {"agent_0", "agent_1"})
    served += SumOf(ReadFile(dir / (std::string(agent) + ".log")), "([0-9]+) frames served on demand");
  EXPECT_GT(served, 0);
}

TEST(NetworkCli, TheMagmaMergeAsksTheAgentsForFramesAndGivesTheMapOfOneRun) {
  const std::string d = std::string(MAGIST3R_SOURCE_DIR) + "/data/";
  ExpectAFramesOnDemandMergeAsInOneRun(
      "net_magma", {"--merge", "magma", "--vggt-omega-weights", d + "vggt_omega/parity/dev.safetensors",
                    "--vggt-omega-config", d + "vggt_omega/parity/dev.json", "--salad-weights",
                    d + "salad/parity/dev.safetensors", "--salad-config", d + "salad/parity/dev.json",
                    "--magma-random-weights", "--magma-config", d + "magma/magma_tiny.json", "--backbone-resolution",
                    "64"},
      1);  // random weights: MAGMA's registrations are refused, and agent_1 stays apart
}

TEST(NetworkCli, TheJointMergeAsksTheAgentsForFramesAndGivesTheMapOfOneRun) {
  ExpectAFramesOnDemandMergeAsInOneRun("net_joint", {"--merge", "joint"}, 2);
  Scratch dir("net_joint_bad");
  // A source that cannot predict two agents' frames in one window is named.
  const CliResult bad = RunMagist3r({"server", "--listen", "127.0.0.1:0", "--store", dir / "bad.db", "--out",
                                     dir / "bad", "--merge", "joint", "--source", "rgbd", "--quiet"},
                                    60);
  EXPECT_NE(bad.code, 0);
  EXPECT_NE(bad.output.find("--merge joint"), std::string::npos) << bad.output;
}

}  // namespace
}  // namespace magist3r::clitest
