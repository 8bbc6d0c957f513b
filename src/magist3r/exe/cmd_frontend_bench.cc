// `magist3r frontend-bench`: input frames per second of the learned front end
// for several agents sharing one network: every agent sends `--stride` new
// frames, and each time a window of `--window` frames (the newest) goes
// through VGGT-Omega (or VGGT) and one of its frames through SALAD, agent
// after agent. Random weights: the timing does not depend on their values.
#include <algorithm>
#include <cstdio>
#include <memory>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

#include "magist3r/exe/commands.h"
#include "magist3r/exe/network_cli.h"
#include "magist3r/util/check.h"
#include "magist3r/util/timer.h"

#ifdef MAGIST3R_HAVE_VGGT
#include "magist3r/nn/salad/salad_runner.h"
#include "magist3r/nn/vggt/vggt_runner.h"
#include "magist3r/nn/vggt_omega/vggt_omega_runner.h"
#endif

namespace magist3r::cli {

#ifdef MAGIST3R_HAVE_VGGT
namespace {

struct FrontendArgs {
  std::string model = "vggt-omega";
  std::string config;        // backbone configuration (default: the released 1B)
  std::string salad_config;  // default: the released SALAD
  bool salad = true;
  std::string device = "cpu";
  int threads = 0;
  int agents = 2;
  int window = 10;
  int stride = 5;
  int rounds = 3;  // timed windows per agent
  bool batch_agents = false;  // VGGT-Omega: every agent's window in one forward pass
  int height = 0;  // 0: the model's usual size (VGGT-Omega 368x480, VGGT 392x518)
  int width = 0;
  BenchOutput output;
};

void RunFrontendBench(FrontendArgs args) {
  MAGIST3R_REQUIRE(args.model == "vggt-omega" || args.model == "vggt", "--model must be vggt-omega or vggt, got \"",
                   args.model, "\"");
  MAGIST3R_REQUIRE(args.agents >= 1 && args.agents <= 64, "--agents must be in [1, 64], got ", args.agents);
  MAGIST3R_REQUIRE(args.window >= 1 && args.window <= 64, "--window must be in [1, 64], got ", args.window);
  MAGIST3R_REQUIRE(args.stride >= 1 && args.stride <= args.window, "--stride must be in [1, --window = ",
                   args.window, "], got ", args.stride);
  MAGIST3R_REQUIRE(args.rounds >= 1 && args.rounds <= 1000, "--rounds must be in [1, 1000], got ", args.rounds);
  if (args.height == 0) args.height = args.model == "vggt" ? 392 : 368;
  if (args.width == 0) args.width = args.model == "vggt" ? 518 : 480;
  CheckBenchSizes("--window", args.window, args.height, args.width, args.rounds);
  args.output.Check();
  MAGIST3R_REQUIRE(!args.batch_agents || args.model == "vggt-omega",
                   "--batch-agents: only for --model vggt-omega");

  Timer load_timer;
  std::unique_ptr<VggtRunner> vggt;
  std::unique_ptr<VggtOmegaRunner> omega;
  std::int64_t parameters = 0;
  if (args.model == "vggt") {
    VggtRunnerOptions o;
    o.config = args.config;
    o.device = args.device;
    o.num_threads = args.threads;
    o.random_weights = true;
    vggt = VggtRunner::Create(o);
    parameters += vggt->num_parameters();
  } else {
    VggtOmegaRunnerOptions o;
    o.config = args.config;
    o.device = args.device;
    o.num_threads = args.threads;
    o.random_weights = true;
    omega = VggtOmegaRunner::Create(o);
    parameters += omega->num_parameters();
  }
  std::unique_ptr<SaladRunner> salad;
  if (args.salad) {
    SaladRunnerOptions o;
    o.config = args.salad_config;
    o.device = args.device;
    o.num_threads = args.threads;
    o.random_weights = true;
    salad = SaladRunner::Create(o);
    parameters += salad->num_parameters();
  }
  std::printf("frontend-bench: %s%s, %lld parameters (random), device %s; %d agents, windows of %d frames every %d "
              "frames, %dx%d\n",
              args.model.c_str(), args.salad ? " + SALAD" : "", static_cast<long long>(parameters), args.device.c_str(),
              args.agents, args.window, args.stride, args.width, args.height);
  std::printf("  networks ready in %.2f s\n", load_timer.Seconds());
  // One stream of random frames per agent (values do not matter for timing).
  const std::vector<float> frames = RandomImages(args.window, args.height, args.width);
  const std::size_t frame_values = static_cast<std::size_t>(3) * args.height * args.width;
  const std::vector<float> keyframe(frames.begin(), frames.begin() + static_cast<std::ptrdiff_t>(frame_values));
  // One round: every agent's newest window through the shared network, in
  // turn, or (--batch-agents) all of them in one forward pass.
  std::vector<float> batched, keyframes;
  if (args.batch_agents) {
    for (int a = 0; a < args.agents; ++a) {
      batched.insert(batched.end(), frames.begin(), frames.end());
      keyframes.insert(keyframes.end(), keyframe.begin(), keyframe.end());
    }
  }
  auto round = [&] {
    if (args.batch_agents) {
      omega->RunRaw(batched, args.agents * args.window, args.height, args.width, args.agents);
      if (salad) salad->Run(keyframes, args.agents, args.height, args.width);
      return;
    }
    for (int a = 0; a < args.agents; ++a) {
      if (vggt) vggt->RunRaw(frames, args.window, args.height, args.width);
      else omega->RunRaw(frames, args.window, args.height, args.width);
      if (salad) salad->Run(keyframe, 1, args.height, args.width);
    }
  };
  const double frames_per_round = static_cast<double>(args.agents) * args.stride;
  const BenchRuns t = TimeOnDevice(
      args.device, args.rounds, std::max(args.output.warmup, 1), round,
      [&](double s) { return StrCat(s, " s per round (", frames_per_round / s, " input frames/s)"); });
  double total = 0;
  for (double s : t.times) total += s;
  const double fps = frames_per_round * static_cast<double>(t.times.size()) / total;
  std::printf("  %.2f input frames/s for %d agents (%.2f per agent), best round %.3f s; peak RSS %.0f MiB%s\n", fps,
              args.agents, fps / args.agents, t.best, Mib(PeakRssBytes()), PeakGpuNote(t).c_str());
  WriteBenchJson(args.output, "frontend-" + args.model, args.device, IsCudaDevice(args.device) ? "bf16" : "none",
                 args.threads, parameters,
                 StrCat("{\"agents\": ", args.agents, ", \"window\": ", args.window, ", \"stride\": ", args.stride,
                        ", \"height\": ", args.height, ", \"width\": ", args.width, ", \"salad\": ",
                        args.salad ? "true" : "false", ", \"batch_agents\": ", args.batch_agents ? "true" : "false",
                        ", \"input_frames_per_s\": ", fps, "}"),
                 t);
}

}  // namespace

void AddFrontendBenchCommand(CLI::App& app) {
  auto args = std::make_shared<FrontendArgs>();
  auto* cmd = app.add_subcommand(
      "frontend-bench",
      "Input frames per second of the learned front end (VGGT-Omega or VGGT windows + SALAD) for N agents sharing "
      "one network (random weights)");
  cmd->add_option("--model", args->model, "vggt-omega or vggt")->capture_default_str();
  cmd->add_option("--config", args->config, "Backbone configuration JSON (default: the released 1B)");
  cmd->add_option("--salad-config", args->salad_config, "SALAD configuration JSON (default: the released one)");
  cmd->add_flag("!--no-salad", args->salad, "Leave SALAD out");
  cmd->add_option("--device", args->device, "Torch device: cpu, cuda, cuda:N")->capture_default_str();
  cmd->add_option("--threads", args->threads, "Torch intra-op threads (0 = default)")->capture_default_str();
  cmd->add_option("--agents", args->agents, "Agents sharing the network")->capture_default_str();
  cmd->add_option("--window", args->window, "Frames per window")->capture_default_str();
  cmd->add_option("--stride", args->stride, "New frames per window (a window every N-th frame)")
      ->capture_default_str();
  cmd->add_option("--rounds", args->rounds, "Timed rounds (one window per agent each)")->capture_default_str();
  cmd->add_flag("--batch-agents", args->batch_agents,
                "VGGT-Omega: every agent's window in one forward pass (a batch of windows; each attends only to "
                "its own frames), SALAD on all keyframes at once");
  cmd->add_option("--height", args->height, "Frame height (0: 368 for VGGT-Omega, 392 for VGGT)");
  cmd->add_option("--width", args->width, "Frame width (0: 480 for VGGT-Omega, 518 for VGGT)");
  AddBenchOutputOptions(cmd, args->output);
  cmd->callback([args] { RunFrontendBench(*args); });
}
#else
void AddFrontendBenchCommand(CLI::App& app) {
  auto* cmd = app.add_subcommand("frontend-bench", "The learned front end's speed (not available: built without LibTorch)");
  cmd->allow_extras();
  cmd->callback([] {
    ThrowError("magist3r frontend-bench: this binary was built without LibTorch (MAGIST3R_WITH_TORCH=OFF)");
  });
}
#endif

}  // namespace magist3r::cli
