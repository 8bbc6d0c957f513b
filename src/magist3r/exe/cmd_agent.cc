// `magist3r agent`: one agent as a process (docs/network.md). Reads its video
// from the dataset, runs its point-map source, builds and merges submaps and
// sends each to the map server (`magist3r server`) as soon as it is made;
// the server's optimised poses come back on a stream. A server that is down
// or restarting is waited for (--retry-for); what the server refuses ends the
// agent with the server's message.
#include <chrono>
#include <cstdio>
#include <thread>

#include <CLI/CLI.hpp>

#include "magist3r/exe/commands.h"
#include "magist3r/exe/run_support.h"
#include "magist3r/frontend/source_factory.h"
#include "magist3r/io/dataset.h"
#include "magist3r/loop/global_descriptor.h"
#include "magist3r/map/agent_pipeline.h"
#include "magist3r/net/agent_client.h"
#include "magist3r/util/check.h"

namespace magist3r::cli {
namespace {

struct AgentArgs {
  net::AgentClientOptions client;
  std::string dataset;
  std::string format = "auto";
  PointMapSourceOptions source;
  AgentPipelineOptions pipeline;
  std::string sim_preset = "vggt-like";
  std::vector<std::string> sim_sets;
  std::string token_file, tls_ca;
  std::string salad_weights, salad_config;  // the server's descriptor is salad
  double linger = 600;  // seconds serving frames after the end
  int point_precision = 16;
  bool quiet = false;
};

void AgentCommand(AgentArgs& a) {
  MAGIST3R_REQUIRE(a.point_precision == 16 || a.point_precision == 32, "--point-precision must be 16 (quantised) or "
                   "32 (float), got ", a.point_precision);
  a.client.quantise_points = a.point_precision == 16;
  a.client.Check();
  a.source.simulated = SimulatedOptionsFromFlags(a.sim_preset, a.source.simulated.width, a.source.simulated.seed,
                                                 a.sim_sets);
  a.source.Check();
  a.pipeline.progress = !a.quiet;
  a.pipeline.Check();
  if (!a.token_file.empty()) a.client.token = ReadOptionFile(a.token_file, "--token-file", true);
  if (!a.tls_ca.empty()) a.client.tls_ca_pem = ReadOptionFile(a.tls_ca, "--tls-ca", false);
  DatasetOptions dopt;
  dopt.format = a.format;
  const auto dataset = OpenDataset(a.dataset, dopt);
  const AgentSequence& seq = dataset->Agent(a.client.agent);
  auto source = CreatePointMapSource(a.source);

  // The frames the server may ask for (the joint merge) are read from a
  // second opening of the dataset: the pipeline's readers stay its own.
  const auto frames_dataset = OpenDataset(a.dataset, dopt);
  const AgentSequence& frames_seq = frames_dataset->Agent(a.client.agent);
  net::AgentClient client(a.client);
  const net::HelloResult hello = client.Hello(&frames_seq);
  if (hello.serve_frames) client.StartServingFrames(&frames_seq);
  // The keyframe's descriptor and features are computed here, with the
  // server's descriptor: bow-orb (the same vocabulary) or salad (the same
  // weights, given to both).
  GlobalDescriptorOptions dso;
  dso.orb = hello.orb;
  if (hello.descriptor == "salad") {
    MAGIST3R_REQUIRE(!a.salad_weights.empty(), "map server ", a.client.server, " retrieves with descriptor 'salad': "
                     "give this agent the server's SALAD weights with --salad-weights W (and --salad-config C "
                     "where the server has one)");
    dso.name = "salad";
    dso.salad.weights = a.salad_weights;
    dso.salad.config = a.salad_config;
    dso.salad.device = a.source.vggt.device;
  } else {
    MAGIST3R_REQUIRE(hello.descriptor == "bow-orb", "map server ", a.client.server, " retrieves with descriptor '",
                     hello.descriptor, "', which this agent does not know (bow-orb, salad)");
    MAGIST3R_REQUIRE(a.salad_weights.empty() && a.salad_config.empty(), "--salad-weights: map server ",
                     a.client.server, " retrieves with bow-orb, not salad (leave the SALAD options out)");
  }
  MessageOptions needs;
  needs.descriptor = CreateGlobalDescriptor(dso);
  needs.orb = hello.orb;
  needs.keyframe_dense = hello.keyframe_dense;
  MAGIST3R_REQUIRE(hello.keyframe_depth_width >= 0, "map server ", a.client.server,
                   ": field keyframe_depth_width is negative (", hello.keyframe_depth_width, ")");
  needs.keyframe_depth_width = hello.keyframe_depth_width;
  MAGIST3R_REQUIRE(needs.descriptor->dimension() == hello.descriptor_dimension, "map server ", a.client.server,
                   ": its ", hello.descriptor, " descriptor has ", hello.descriptor_dimension, " dimensions, this agent's ",
                   needs.descriptor->dimension(),
                   dso.name == "salad" ? " (both must load the same SALAD weights and configuration)"
                                       : " (both must load the same orb_vocabulary.bin)");
  if (hello.durable_submaps > 0)
    std::printf("magist3r agent %s: the server holds %d of its submaps already; they are not sent again\n",
                a.client.agent.c_str(), hello.durable_submaps);
  client.StartPoseStream();
  AgentPipeline pipeline(seq, *source, a.pipeline);
  int skipped = 0;
  pipeline.SetSubmapCallback([&](const AgentMap& map, int index) {
    if (index < hello.durable_submaps) {
      ++skipped;
      return;
    }
    client.Submit(MakeSubmapMessage(map, index, needs));
  });
  pipeline.Run();
  client.Finish(pipeline.stats());
  // The server may still ask for this agent's frames (a later loop of another
  // agent to one of its submaps): they are served until the server ends.
  if (hello.serve_frames) {
    if (!a.quiet)
      std::printf("magist3r agent %s: finished; serving its frames until the server ends (at most --linger %.0f s)\n",
                  a.client.agent.c_str(), a.linger);
    std::fflush(stdout);
    if (!client.WaitUntilFramesEnd(a.linger))
      std::printf("magist3r agent %s: stopped serving frames after --linger %.0f s\n", a.client.agent.c_str(), a.linger);
    client.StopServingFrames();
  }
  // The poses of the last submap: the server publishes them once it served it.
  const int submaps = pipeline.map().NumSubmaps();
  for (int i = 0; i < 40 && static_cast<int>(client.LatestPoses().world_from_submap.size()) < submaps; ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  client.StopPoseStream();
  const PublishedPoses poses = client.LatestPoses();
  int in_world = 0;
  for (bool b : poses.in_world) in_world += b;
  const net::ClientStats st = client.stats();
  const AgentRunStats& ps = pipeline.stats();
  std::printf("magist3r agent %s: %d frames, %d submaps: %d sent, %d already on the server, %d duplicates, %d "
              "retries, %.2f MB, %.1f ms per submit; %lld frames served on demand (%.2f MB); %lld pose updates, the "
              "last (version %lld) with %d of %zu submaps in the world frame\n",
              a.client.agent.c_str(), ps.frames_used - ps.frames_skipped, submaps, st.accepted, skipped, st.duplicates,
              st.retries, st.bytes_sent / 1e6,
              st.accepted + st.duplicates > 0 ? 1e3 * st.submit_seconds / (st.accepted + st.duplicates) : 0.0,
              static_cast<long long>(st.frames_served), st.frame_bytes_sent / 1e6, static_cast<long long>(st.pose_updates),
              static_cast<long long>(poses.version), in_world, poses.world_from_submap.size());
}

}  // namespace

void AddAgentCommand(CLI::App& app) {
  auto a = std::make_shared<AgentArgs>();
  auto* cmd = app.add_subcommand("agent", "One agent as a process: its submaps to a map server (magist3r server)");
  cmd->add_option("--server", a->client.server, "The map server, HOST:PORT")->required();
  cmd->add_option("--dataset", a->dataset, "Dataset folder (or video file)")->required();
  cmd->add_option("--agent", a->client.agent, "This agent's name in the dataset (and on the server)")->required();
  cmd->add_option("--format", a->format, "Dataset layout: auto, replica, aria, tum, scannet, scannetpp, ase, images, video")
      ->capture_default_str();
  cmd->add_option("--source", a->source.name, "Point-map source: " + PointMapSourceNames())->capture_default_str();
  cmd->add_option("--sim-preset", a->sim_preset, "simulated source: error model preset (mild, vggt-like, hard)")
      ->capture_default_str();
  cmd->add_option("--sim", a->sim_sets, "simulated source: set one error-model field, KEY=VALUE (repeatable)");
  cmd->add_option("--width", a->source.simulated.width, "simulated source: prediction width (0 = native)")
      ->capture_default_str();
  cmd->add_option("--seed", a->source.simulated.seed, "simulated source: seed of its errors")->capture_default_str();
  cmd->add_option("--weights", a->source.vggt.weights, "vggt source: the network's weights (safetensors)");
  cmd->add_option("--device", a->source.vggt.device, "vggt source: cpu, cuda or cuda:N")->capture_default_str();
  cmd->add_option("--align", a->pipeline.aligner_name, "Intra-agent merge: overlap or ricp")->capture_default_str();
  cmd->add_option("--stride", a->pipeline.window.frame_stride, "Take every s-th video frame")->capture_default_str();
  cmd->add_option("--window", a->pipeline.window.window_size, "Frames per window (m)")->capture_default_str();
  cmd->add_option("--overlap", a->pipeline.window.overlap, "Frames shared by consecutive windows (o)")
      ->capture_default_str();
  cmd->add_option("--salad-weights", a->salad_weights,
                  "When the server retrieves with salad: the same SALAD weights (the agent computes the descriptor)");
  cmd->add_option("--salad-config", a->salad_config, "When the server retrieves with salad: its SALAD configuration");
  cmd->add_option("--token-file", a->token_file, "The server's token (a file holding it)");
  cmd->add_option("--tls-ca", a->tls_ca, "TLS: the certificate that signed the server's (PEM)");
  cmd->add_option("--deadline", a->client.deadline_seconds, "Seconds one call may take")->capture_default_str();
  cmd->add_option("--retry-for", a->client.retry_seconds,
                  "Seconds to keep retrying a call while the server is unreachable or busy")
      ->capture_default_str();
  cmd->add_option("--point-precision", a->point_precision,
                  "Bits per coordinate of the submap points sent: 16 (steps of 1/65535 of the submap's extent, about "
                  "40 % smaller messages) or 32 (float, exact)")
      ->capture_default_str();
  cmd->add_option("--linger", a->linger,
                  "With a server that asks for frames (--merge joint): seconds to go on serving them after this "
                  "agent's end, until the server ends")
      ->capture_default_str();
  cmd->add_flag("--quiet", a->quiet, "No progress bar");
  cmd->callback([a] { AgentCommand(*a); });
}

}  // namespace magist3r::cli
