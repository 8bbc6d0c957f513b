// `magist3r server`: the map server as a process (docs/network.md). Agents
// (`magist3r agent`) connect over gRPC; every acknowledged submap is in the
// SQLite store, and a server started again on the same store carries on
// where it stopped. When --agents agents have finished (or on SIGINT /
// SIGTERM) it runs the final optimisation and writes what `magist3r run`
// writes: trajectories, global.ply, run.json (and metrics with --dataset).
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <thread>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "magist3r/exe/commands.h"
#include "magist3r/exe/live_view.h"
#include "magist3r/exe/magma_files.h"
#ifdef MAGIST3R_HAVE_VGGT
#include "magist3r/exe/magma_loop_predictor.h"
#endif
#include "magist3r/exe/run_support.h"
#include "magist3r/io/dataset.h"
#include "magist3r/map/reconstruction.h"
#include "magist3r/net/codec.h"
#include "magist3r/net/magist3r.pb.h"
#include "magist3r/net/frame_broker.h"
#include "magist3r/net/map_service.h"
#include "magist3r/frontend/source_factory.h"
#include "magist3r/util/check.h"
#include "magist3r/util/strings.h"
#include "magist3r/util/timer.h"

namespace magist3r::cli {
namespace {

struct ServerArgs {
  std::string listen = "127.0.0.1:50051";
  std::string store;
  std::string out;
  std::string dataset;  // optional: evaluate against its ground truth at the end
  int agents = 0;
  std::string token_file, tls_cert, tls_key;
  std::string port_file;
  std::string world_agent;
  std::string agent_order;
  std::string http, http_port_file;
  std::string merge = "points";
  bool no_pgo = false;
  bool cloud_verification = false;
  bool loop_icp_refine = MapServerOptions{}.loop_icp_refine;
  int loop_views = OrbOptions{}.views;
  int link_min_views = ComponentLinkerOptions{}.link_min_views;
  bool pcm_agent_wide = ComponentLinkerOptions{}.pcm_agent_wide;
  double pcm_drift = ComponentLinkerOptions{}.pcm_drift;
  int refused_link_retry = ComponentLinkerOptions{}.refused_retry_submaps;
  bool link_consensus = ComponentLinkerOptions{}.clique_consensus;
  int loop_proposals = MapServerOptions{}.loop_proposals;
  int loop_optimize_interval = 0;
  int local_optimization_nodes = MapServerOptions{}.local_optimization_nodes;
  int free_space_depth_width = LinkValidatorOptions{}.depth_width;
  double max_wait = 10.0;
  int inbox_capacity = 8;
  int max_message_mb = 256;
  std::string descriptor = "bow-orb", salad_weights, salad_config, device = "cpu";
  // --merge joint: the server's own point-map source (the agents' frames on demand).
  PointMapSourceOptions source;
  std::string sim_preset = "vggt-like";
  std::vector<std::string> sim_sets;
  int joint_frames = 0;  // 0: the default
  MagmaFiles magma;      // --merge magma (salad weights: salad_weights)
  double max_submits_per_second = 20;
  int max_agents = 1000;
  bool overwrite = false;
  bool quiet = false;
};

// What the agent sent with its end (empty before it finished).
AgentRunStats StatsFromStore(const std::string& bytes) {
  magist3r::v1::AgentStats p;
  if (bytes.empty() || !p.ParseFromString(bytes)) return {};
  return net::DecodeAgentStats(p);
}

void ServerCommand(const ServerArgs& a) {
  MAGIST3R_REQUIRE(!a.store.empty(), "--store: the map store file is required (SQLite; created when missing)");
  MAGIST3R_REQUIRE(a.agents >= 0 && a.agents <= 100000, "--agents must be in [0, 100000] (0: run until SIGINT), got ",
                   a.agents);
  MAGIST3R_REQUIRE(a.max_message_mb >= 1 && a.max_message_mb <= 2047, "--max-message-mb must be in [1, 2047], got ",
                   a.max_message_mb);
  MAGIST3R_REQUIRE(a.tls_cert.empty() == a.tls_key.empty(), "--tls-cert and --tls-key go together");
  MapServerOptions so;
  so.merge = ParseMergeStrategy(a.merge);
#ifndef MAGIST3R_HAVE_VGGT
  MAGIST3R_REQUIRE(so.merge != MergeStrategy::kMagma,
                   "--merge magma: this binary was built without LibTorch (MAGIST3R_WITH_TORCH=OFF)");
#endif
  if (a.joint_frames > 0) so.merger.joint_frames_per_side = a.joint_frames;
  so.optimize = !a.no_pgo;
  so.cloud_verification = a.cloud_verification;
  so.loop_icp_refine = a.loop_icp_refine;
  so.loop.orb.views = a.loop_views;  // the agents extract as many views (MessageNeeds)
  so.linker.link_min_views = a.link_min_views;
  so.linker.pcm_agent_wide = a.pcm_agent_wide;
  so.linker.pcm_drift = a.pcm_drift;
  so.linker.refused_retry_submaps = a.refused_link_retry;
  so.linker.clique_consensus = a.link_consensus;
  so.loop_proposals = a.loop_proposals;
  so.loop_optimize_interval = a.loop_optimize_interval;
  so.local_optimization_nodes = a.local_optimization_nodes;
  so.free_space.depth_width = a.free_space_depth_width;
  // The retrieval descriptor, which the agents compute on their side with
  // the same vocabulary or weights; the server keeps one for submaps sent
  // without features.
  so.loop.descriptor.name = a.descriptor;
  so.loop.descriptor.salad.weights = a.salad_weights;
  so.loop.descriptor.salad.config = a.salad_config;
  so.loop.descriptor.salad.device = a.device;
  MAGIST3R_REQUIRE(a.descriptor == "salad" || so.merge == MergeStrategy::kMagma ||
                       (a.salad_weights.empty() && a.salad_config.empty()),
                   "--salad-weights and --salad-config need --descriptor salad or --merge magma");
  MagmaFiles magma = a.magma;
  magma.salad_weights = a.salad_weights;
  magma.salad_config = a.salad_config;
  magma.device = a.device;
  if (so.merge == MergeStrategy::kMagma) magma.Check();
  // SALAD's cosine scores: the authors' threshold 0.70, as magist3r run.
  if (a.descriptor == "salad") so.loop.database.tau_loop = 0.70;
  so.scheduler.max_wait_seconds = a.max_wait;
  so.scheduler.inbox_capacity = a.inbox_capacity;
  so.Check();
  net::MapServiceOptions no;
  no.listen = a.listen;
  no.max_message_bytes = a.max_message_mb << 20;
  no.max_submits_per_second = a.max_submits_per_second;
  no.max_agents = a.max_agents;
  no.Check();
  if (!a.world_agent.empty()) no.agents = {a.world_agent};
  if (!a.agent_order.empty()) {
    no.agents.clear();
    for (const std::string& name : Split(a.agent_order, ',')) {
      net::CheckAgentName(name, "--agent-order");
      MAGIST3R_REQUIRE(std::find(no.agents.begin(), no.agents.end(), name) == no.agents.end(), "--agent-order: ",
                       name, " twice");
      no.agents.push_back(name);
    }
    MAGIST3R_REQUIRE(a.world_agent.empty() || no.agents[0] == a.world_agent, "--agent-order starts with ",
                     no.agents[0], ", but --world-agent is ", a.world_agent, " (the first agent defines the world)");
  }
  if (!a.token_file.empty()) no.token = ReadOptionFile(a.token_file, "--token-file", true);
  {
    // Anything but loopback is reachable by others: it needs a token.
    const std::string host = SplitHostPort(a.listen, "--listen", 0).host;
    const bool loopback = host == "127.0.0.1" || host == "localhost" || host == "[::1]" || host == "::1";
    MAGIST3R_REQUIRE(loopback || !no.token.empty(), "--listen ", a.listen,
                     ": an address other than loopback needs --token-file (agents must present the token)");
  }
  if (!a.tls_cert.empty()) {
    no.tls_cert_pem = ReadOptionFile(a.tls_cert, "--tls-cert", false);
    no.tls_key_pem = ReadOptionFile(a.tls_key, "--tls-key", false);
  }
  std::unique_ptr<Dataset> dataset;
  if (!a.dataset.empty()) dataset = OpenDataset(a.dataset, {});
  bool created_out = false;
  const std::vector<std::string> previous = PrepareRunOutputFolder(a.out, a.dataset, a.overwrite, &created_out);

  // --merge joint: the frames of both agents of a loop come from the agents
  // on demand (net/frame_broker.h), predicted by the server's own source.
  // --merge magma the same way, MAGMA and its backbones on the server.
  std::unique_ptr<net::FrameBroker> frames;
  JointPredictor joint;
  MagmaPredictor magma_predictor;
  if (so.merge == MergeStrategy::kJoint || so.merge == MergeStrategy::kMagma) {
    PointMapSourceOptions src = a.source;
    src.simulated = SimulatedOptionsFromFlags(a.sim_preset, src.simulated.width, src.simulated.seed, a.sim_sets);
    src.Check();
    std::shared_ptr<PointMapSource> source = CreatePointMapSource(src);
    frames = std::make_unique<net::FrameBroker>();
    no.frames = frames.get();
    const auto sequence_of = [broker = frames.get()](const std::string& agent) { return broker->Sequence(agent); };
    if (so.merge == MergeStrategy::kJoint) {
      MAGIST3R_REQUIRE(source->SupportsJointWindows(), "--merge joint: source '", source->name(),
                       "' cannot predict a window of several agents' frames (--source simulated or vggt)");
      joint = MakeJointPredictor(source, sequence_of);
    }
#ifdef MAGIST3R_HAVE_VGGT
    if (so.merge == MergeStrategy::kMagma) magma_predictor = MakeMagmaLoopPredictor(magma, source, sequence_of);
#endif
  }

  Timer timer;
  MapStore store(a.store);
  RunResult result;
  result.server = std::make_unique<MapServer>(so, nullptr, std::move(joint), std::move(magma_predictor));
  MapServer& server = *result.server;
  LiveMap live;
  std::unique_ptr<LiveViewServer> live_server;
  if (!a.http.empty()) {
    live_server = StartLiveView(live, server, a.http, a.http_port_file, "server");
    no.on_accepted = [&live](const SubmapMessage& m) { live.Add(m); };
  }
  const net::Recovery recovery = net::RecoverFromStore(store, server, no.limits, no.on_accepted);
  if (recovery.submaps > 0 || recovery.agents > 0)
    std::printf("magist3r server: store %s: %lld submaps of %d agents (%d finished) taken up again\n",
                a.store.c_str(), static_cast<long long>(recovery.submaps), recovery.agents, recovery.finished_agents);
  net::MapService service(server, &store, no);
  std::printf("magist3r server: listening on %s (port %d)%s%s, store %s\n", a.listen.c_str(), service.port(),
              no.token.empty() ? "" : ", token required", no.tls_cert_pem.empty() ? "" : ", TLS", a.store.c_str());
  std::fflush(stdout);
  const std::atomic<bool>& stop = StopRequested();  // SIGINT / SIGTERM from here on
  if (!a.port_file.empty()) WritePortFile(a.port_file, service.port(), "--port-file");
  std::thread status;
  std::atomic<bool> done{false};
  if (!a.quiet) status = std::thread([&] {
    std::int64_t last = -1;
    while (!done) {
      for (int i = 0; i < 50 && !done; ++i) std::this_thread::sleep_for(std::chrono::milliseconds(100));
      const std::int64_t n = store.TotalSubmaps();
      if (n != last && !done)
        std::fprintf(stderr, "magist3r server: %lld submaps durable, %lld refused calls\n", static_cast<long long>(n),
                     static_cast<long long>(service.rejected_messages()));
      last = n;
    }
  });
  const bool all_finished = service.WaitForAgents(a.agents, stop);
  done = true;
  if (status.joinable()) status.join();
  // No more submaps; the agents' frames still come while the last ones are
  // served (the joint merge), then everything stops.
  service.StopTakingSubmaps();
  server.Finish();
  service.Shutdown();
  service.SavePoses();  // the final optimisation's
  live_server.reset();
  std::vector<std::string> unfinished;
  for (const StoredAgent& s : store.Agents()) {
    AgentResult r;
    r.agent = s.name;
    r.stats = StatsFromStore(s.stats);
    const auto& known = server.agents();
    r.map = std::find(known.begin(), known.end(), s.name) != known.end()
                ? std::make_unique<AgentMap>(server.agent_map(s.name))
                : std::make_unique<AgentMap>(s.name);
    if (!s.finished) unfinished.push_back(s.name);
    result.agents.push_back(std::move(r));
  }
  if (result.agents.empty()) {
    std::printf("magist3r server: stopped; no agent connected, nothing to write\n");
    std::error_code ec;
    if (created_out && std::filesystem::is_empty(a.out, ec)) std::filesystem::remove(a.out, ec);
    return;
  }
  result.seconds = timer.Seconds();
  result.peak_rss_bytes = PeakRssBytes();
  RunOptions ro;
  ro.server = so;
  const nlohmann::json options_json = {{"command", "server"}, {"listen", a.listen}, {"store", a.store},
                                       {"agents", a.agents},  {"merge", a.merge},   {"pgo", !a.no_pgo},
                                       {"server_max_wait", a.max_wait}, {"inbox_capacity", a.inbox_capacity},
                                       {"dataset", a.dataset}, {"world_agent", a.world_agent},
                                       {"agent_order", a.agent_order}, {"descriptor", a.descriptor},
                                       {"loop_views", a.loop_views}, {"link_min_views", a.link_min_views},
                                       {"pcm_agent_wide", a.pcm_agent_wide}, {"pcm_drift", a.pcm_drift},
                                       {"refused_link_retry", a.refused_link_retry}, {"link_consensus", a.link_consensus},
                                       {"loop_proposals", a.loop_proposals},
                                       {"salad_weights", a.salad_weights},
                                       {"max_submits_per_second", a.max_submits_per_second},
                                       {"rate_limited_calls", service.rate_limited_calls()},
                                       {"recovered_submaps", recovery.submaps},
                                       {"accepted_submaps", service.accepted_submaps()},
                                       {"duplicate_submaps", service.duplicate_submaps()},
                                       {"refused_calls", service.rejected_messages()}};
  RemoveRunFiles(a.out, previous);
  const nlohmann::json run = WriteRunOutputs(a.out, result, ro, options_json);
  store.PutResult("run.json", run.dump());
  std::printf("magist3r server: %zu agent%s, %lld submaps (%lld taken up from the store, %lld duplicates, %lld "
              "refused calls)%s\n%s  outputs in %s\n",
              result.agents.size(), result.agents.size() == 1 ? "" : "s",
              static_cast<long long>(store.TotalSubmaps()), static_cast<long long>(recovery.submaps),
              static_cast<long long>(service.duplicate_submaps()), static_cast<long long>(service.rejected_messages()),
              all_finished ? "" : "; stopped before every agent finished", RunSummary(result).c_str(), a.out.c_str());
  if (!unfinished.empty()) {
    std::string names;
    for (const std::string& n : unfinished) names += (names.empty() ? "" : ", ") + n;
    std::printf("  not finished: %s (their submaps are in %s: start the server again on it to go on)\n",
                names.c_str(), a.store.c_str());
  }
  if (dataset) {
    std::vector<std::string> names;
    for (const AgentResult& r : result.agents) names.push_back(r.agent);
    EvaluateRunFolder(*dataset, a.out, names);
  }
}

}  // namespace

void AddServerCommand(CLI::App& app) {
  auto a = std::make_shared<ServerArgs>();
  auto* cmd = app.add_subcommand("server", "The map server as a process: agents connect over gRPC (magist3r agent)");
  cmd->add_option("--listen", a->listen, "Address to listen on, HOST:PORT (port 0: any free port; loopback by default)")
      ->capture_default_str();
  cmd->add_option("--store", a->store, "The durable map (SQLite file; created when missing, taken up when it exists)")
      ->required();
  cmd->add_option("--out", a->out, "Output folder for the final map (as magist3r run writes it)")->required();
  cmd->add_option("--agents", a->agents,
                  "Finish and write the map once this many agents have finished (0: run until SIGINT/SIGTERM)")
      ->capture_default_str();
  cmd->add_option("--dataset", a->dataset, "Dataset with ground truth: evaluate the final map against it");
  cmd->add_option("--token-file", a->token_file, "Agents must present the token in this file");
  cmd->add_option("--tls-cert", a->tls_cert, "TLS: the server's certificate chain (PEM)");
  cmd->add_option("--tls-key", a->tls_key, "TLS: the server's private key (PEM)");
  cmd->add_option("--agent-order", a->agent_order,
                  "Agents registered at start in this order, A,B,...: the first defines the world, and with "
                  "--server-max-wait -1 the map is then the one `magist3r run` makes (others register as they say "
                  "Hello)");
  cmd->add_option("--world-agent", a->world_agent,
                  "This agent defines the world frame (default: the first agent to connect)");
  cmd->add_option("--http", a->http, "Serve the live 3D view on HOST:PORT while agents run (port 0: any)");
  cmd->add_option("--http-port-file", a->http_port_file, "--http: write the port to this file once listening");
  cmd->add_option("--port-file", a->port_file, "Write the port listened on to this file once listening");
  cmd->add_option("--merge", a->merge,
                  "Loop merge strategy: points, ricp or joint (joint: the server predicts both agents' frames of a "
                  "loop with its own --source, the frames asked of the agents on demand)")
      ->capture_default_str();
  cmd->add_option("--source", a->source.name, "--merge joint: the server's point-map source")->capture_default_str();
  cmd->add_option("--sim-preset", a->sim_preset, "--merge joint, simulated source: error model preset")
      ->capture_default_str();
  cmd->add_option("--sim", a->sim_sets, "--merge joint, simulated source: one error-model field, KEY=VALUE");
  cmd->add_option("--width", a->source.simulated.width, "--merge joint, simulated source: prediction width")
      ->capture_default_str();
  cmd->add_option("--seed", a->source.simulated.seed, "--merge joint, simulated source: seed of its errors")
      ->capture_default_str();
  cmd->add_option("--weights", a->source.vggt.weights, "--merge joint, vggt source: the network's weights");
  cmd->add_option("--joint-frames", a->joint_frames, "--merge joint: frames of each side in a joint window");
  cmd->add_option("--magma-weights", a->magma.magma_weights, "--merge magma: MAGMA's weights (safetensors)");
  cmd->add_option("--magma-config", a->magma.magma_config, "--merge magma: MAGMA's configuration JSON");
  cmd->add_flag("--magma-random-weights", a->magma.magma_random_weights, "--merge magma: MAGMA at random weights");
  cmd->add_option("--vggt-omega-weights", a->magma.vggt_omega_weights,
                  "--merge magma: the VGGT-Omega backbone's weights (MAGMA's tokens)");
  cmd->add_option("--vggt-omega-config", a->magma.vggt_omega_config, "--merge magma: VGGT-Omega's configuration");
  cmd->add_option("--backbone-resolution", a->magma.backbone_resolution,
                  "--merge magma: the backbones' image size")
      ->capture_default_str();
  cmd->add_flag("--no-pgo", a->no_pgo, "Do not optimise the pose graph (loops still link agents)");
  cmd->add_flag("--cloud-verification", a->cloud_verification,
                "Loops: register an inter-agent candidate that failed feature verification again on the two "
                "submaps' clouds (FPFH RANSAC + ICP), verified by the same dense check (slower; off by default)");
  cmd->add_option("--loop-icp-refine", a->loop_icp_refine,
                  "Loops: refine each verified loop's feature estimate by ICP on the two submaps' clouds, kept "
                  "when it moves the estimate little and passes the dense check (true or false)")
      ->capture_default_str();
  cmd->add_option("--loop-views", a->loop_views,
                  "Loops: views per submap the agents send features of (the keyframe and the frames shared with "
                  "the neighbouring windows); verification tries every pair when the keyframes fail")
      ->capture_default_str();
  cmd->add_option("--link-min-views", a->link_min_views,
                  "Link two components on loops that include one verified on views other than the keyframes "
                  "(--loop-views) only when the free-space check compared at least this many submaps on each side; "
                  "with fewer the link is proposed again as the sides grow, and at the end on the views there are "
                  "(0: at the first check)")
      ->capture_default_str();
  cmd->add_option("--pcm-agent-wide", a->pcm_agent_wide,
                  "Linking: inside a linked map, a loop that does not agree with the map also faces every loop (in "
                  "the graph or waiting) of each of its two agents, with any agent, not only those between its own "
                  "two agents")
      ->capture_default_str();
  cmd->add_option("--pcm-drift", a->pcm_drift,
                  "Linking: inside a linked map, PCM's tolerances for two loops grow by this share per submap "
                  "between their ends on an agent (0: fixed tolerances)")
      ->capture_default_str();
  cmd->add_option("--refused-link-retry", a->refused_link_retry,
                  "Linking: the loops of a link the free-space check refused wait, and the link is proposed again "
                  "once its two sides together hold this many submaps more (0: they are rejected for good)")
      ->capture_default_str();
  cmd->add_option("--link-consensus", a->link_consensus,
                  "Linking: check a link between two maps, and make it, at the Sim(3) that fits every loop of its "
                  "clique, not at its newest loop's (true or false)")
      ->capture_default_str();
  cmd->add_option("--loop-proposals", a->loop_proposals,
                  "Loops: for each verified loop between two components that waits for a second one, verify up "
                  "to this many more keyframe pairs that its hypothesis puts at the same place (0: off)")
      ->capture_default_str();
  cmd->add_option("--local-optimization-nodes", a->local_optimization_nodes,
                  "Map server: above this many nodes, optimise while the map grows only the nodes nearest to "
                  "what changed, at most this many (0: always the whole graph; the final solve is whole)")
      ->capture_default_str();
  cmd->add_option("--free-space-depth-width", a->free_space_depth_width,
                  "Link validation: the agents send keyframe depth maps at most this wide (0 = as predicted)")
      ->capture_default_str();
  cmd->add_option("--optimize-loop-interval", a->loop_optimize_interval,
                  "After a new loop, optimise only when this many submaps came since the last optimisation (0: every loop)")
      ->capture_default_str();
  cmd->add_option("--server-max-wait", a->max_wait,
                  "Longest wait (s) for the agent whose turn it is (negative: lock-step)")
      ->capture_default_str();
  cmd->add_option("--inbox-capacity", a->inbox_capacity, "Submaps queued per agent before it is told to retry")
      ->capture_default_str();
  cmd->add_option("--max-message-mb", a->max_message_mb, "Largest message taken (MiB)")->capture_default_str();
  cmd->add_option("--descriptor", a->descriptor,
                  "Retrieval descriptor the agents compute: bow-orb (ORB words) or salad (--salad-weights here and on "
                  "every agent)")
      ->capture_default_str();
  cmd->add_option("--salad-weights", a->salad_weights,
                  "--descriptor salad or --merge magma: SALAD weights (safetensors)");
  cmd->add_option("--salad-config", a->salad_config, "--descriptor salad or --merge magma: SALAD configuration JSON");
  cmd->add_option("--device", a->device, "--descriptor salad: cpu, cuda or cuda:N")->capture_default_str();
  cmd->add_option("--max-submits-per-second", a->max_submits_per_second,
                  "Rate bound per agent: submits a second on average, bursts of twice as many; more are told to "
                  "retry later (0: no bound)")
      ->capture_default_str();
  cmd->add_option("--max-agents", a->max_agents, "Agents the server registers at most")->capture_default_str();
  cmd->add_flag("--overwrite", a->overwrite, "Replace a previous run in --out");
  cmd->add_flag("--quiet", a->quiet, "No status lines");
  cmd->callback([a] { ServerCommand(*a); });
}

}  // namespace magist3r::cli
