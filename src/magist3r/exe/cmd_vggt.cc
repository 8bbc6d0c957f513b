// `magist3r vggt`: the VGGT network on the images of a safetensors file, the
// outputs written in the layout of data/vggt/parity/dev.safetensors (so that
// parity can be checked on any new vectors without a rebuild).
// `magist3r vggt-bench`: time and peak memory of one window.
#include <cstdio>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

#include "magist3r/exe/commands.h"
#include "magist3r/io/safetensors.h"
#include "magist3r/nn/vggt/vggt_runner.h"
#include "magist3r/util/check.h"
#include "magist3r/util/timer.h"

namespace magist3r::cli {

#ifdef MAGIST3R_HAVE_VGGT
namespace {

struct VggtArgs {
  VggtRunnerOptions runner;
  std::string input;
  std::string output;
};

struct BenchArgs {
  VggtRunnerOptions runner;
  int frames = 2;
  int height = 392;
  int width = 518;
  int repeat = 1;
};

void AddRunnerOptions(CLI::App* cmd, VggtRunnerOptions& o) {
  cmd->add_option("--config", o.config, "VGGT configuration JSON (default: the released VGGT-1B)");
  cmd->add_option("--device", o.device, "Torch device: cpu, cuda, cuda:N")->capture_default_str();
  cmd->add_option("--threads", o.num_threads, "Torch intra-op threads (0 = default)")->capture_default_str();
  cmd->add_option("--frames-chunk", o.frames_chunk_size, "Frames per DPT-head chunk (0 = all)")
      ->capture_default_str();
  cmd->add_option("--attention-mib", o.attention_chunk_mib, "Attention-score budget in MiB")
      ->capture_default_str();
}

double Mib(std::int64_t bytes) { return static_cast<double>(bytes) / (1 << 20); }

void RunVggt(const VggtArgs& args) {
  auto input = SafetensorsFile::Open(args.input);
  std::vector<std::string> cases;
  for (const auto& name : input->Names()) {
    const std::string prefix = "in.", suffix = ".images";
    if (name.size() > prefix.size() + suffix.size() && name.compare(0, prefix.size(), prefix) == 0 &&
        name.compare(name.size() - suffix.size(), suffix.size(), suffix) == 0)
      cases.push_back(name.substr(prefix.size(), name.size() - prefix.size() - suffix.size()));
  }
  MAGIST3R_REQUIRE(!cases.empty(), args.input, ": no 'in.<case>.images' tensors");
  auto runner = VggtRunner::Create(args.runner);
  SafetensorsWriter writer;
  writer.SetMetadata("config", runner->config().ToJson());
  writer.SetMetadata("weights", args.runner.weights);
  for (const auto& c : cases) {
    const TensorView& images = input->Get("in." + c + ".images");
    MAGIST3R_REQUIRE(images.shape.size() == 4 && images.shape[1] == 3, args.input, ": 'in.", c,
                     ".images' must be [S, 3, H, W], got ", ShapeToString(images.shape));
    MAGIST3R_REQUIRE(images.shape[0] <= 1024 && images.shape[2] <= 8192 && images.shape[3] <= 8192,
                     args.input, ": 'in.", c, ".images' has shape ", ShapeToString(images.shape),
                     "; at most [1024, 3, 8192, 8192]");
    Timer timer;
    std::vector<VggtTensor> outputs;
    try {
      outputs = runner->RunRaw(images.ToFloat(), static_cast<int>(images.shape[0]),
                               static_cast<int>(images.shape[2]), static_cast<int>(images.shape[3]));
    } catch (const Error& e) {
      ThrowError(args.input, ", 'in.", c, ".images': ", e.what());
    }
    std::printf("%s: %lld frames %lldx%lld in %.2f s\n", c.c_str(), static_cast<long long>(images.shape[0]),
                static_cast<long long>(images.shape[3]), static_cast<long long>(images.shape[2]),
                timer.Seconds());
    for (const auto& t : outputs) writer.AddF32("out." + c + "." + t.name, t.shape, t.data);
  }
  writer.Write(args.output);
  std::printf("wrote %s\n", args.output.c_str());
}

void RunBench(const BenchArgs& args) {
  MAGIST3R_REQUIRE(args.frames > 0 && args.frames <= 1024, "--frames must be in [1, 1024], got ", args.frames);
  MAGIST3R_REQUIRE(args.height > 0 && args.height <= 8192, "--height must be in [1, 8192], got ", args.height);
  MAGIST3R_REQUIRE(args.width > 0 && args.width <= 8192, "--width must be in [1, 8192], got ", args.width);
  MAGIST3R_REQUIRE(args.repeat > 0 && args.repeat <= 10000, "--repeat must be in [1, 10000], got ", args.repeat);
  VggtRunnerOptions o = args.runner;
  o.random_weights = o.weights.empty();
  Timer load_timer;
  auto runner = VggtRunner::Create(o);
  const double load_s = load_timer.Seconds();
  const std::int64_t rss_model = CurrentRssBytes();
  std::mt19937 rng(0);
  std::uniform_real_distribution<float> uni(0.0f, 1.0f);
  std::vector<float> images(static_cast<std::size_t>(args.frames) * 3 * args.height * args.width);
  for (auto& v : images) v = uni(rng);
  std::printf("vggt-bench: %s weights, %lld parameters, device %s, %d frames %dx%d\n",
              o.random_weights ? "random" : "loaded", static_cast<long long>(runner->num_parameters()),
              runner->device().c_str(), args.frames, args.width, args.height);
  std::printf("  model ready in %.2f s, RSS %.0f MiB\n", load_s, Mib(rss_model));
  double best = 1e30, total = 0;
  for (int r = 0; r < args.repeat; ++r) {
    Timer timer;
    runner->RunRaw(images, args.frames, args.height, args.width);
    const double s = timer.Seconds();
    best = std::min(best, s);
    total += s;
    std::printf("  run %d: %.2f s (%.3f frames/s)\n", r + 1, s, args.frames / s);
  }
  std::printf("  window: best %.2f s, mean %.2f s, %.3f frames/s; peak RSS %.0f MiB (model %.0f MiB)\n", best,
              total / args.repeat, args.frames / best, Mib(PeakRssBytes()), Mib(rss_model));
}

}  // namespace

void AddVggtCommand(CLI::App& app) {
  auto args = std::make_shared<VggtArgs>();
  auto* cmd = app.add_subcommand(
      "vggt", "Run VGGT on every in.<case>.images [S,3,H,W] of a safetensors file; write out.<case>.*");
  cmd->add_option("--weights", args->runner.weights,
                  "VGGT weights (safetensors; convert the released model.pt with "
                  "scripts/convert_vggt_checkpoint.py)")
      ->required();
  cmd->add_option("--input", args->input, "Input safetensors with in.<case>.images in [0, 1]")->required();
  cmd->add_option("--output", args->output, "Output safetensors")->required();
  AddRunnerOptions(cmd, args->runner);
  cmd->callback([args] { RunVggt(*args); });

  auto bench = std::make_shared<BenchArgs>();
  auto* bcmd = app.add_subcommand("vggt-bench", "Time and peak memory of VGGT on one window (random weights "
                                                "unless --weights is given)");
  bcmd->add_option("--weights", bench->runner.weights, "VGGT weights (default: random)");
  bcmd->add_option("--frames", bench->frames, "Frames per window")->capture_default_str();
  bcmd->add_option("--height", bench->height, "Image height (multiple of 14)")->capture_default_str();
  bcmd->add_option("--width", bench->width, "Image width (multiple of 14)")->capture_default_str();
  bcmd->add_option("--repeat", bench->repeat, "Timed runs")->capture_default_str();
  AddRunnerOptions(bcmd, bench->runner);
  bcmd->callback([bench] { RunBench(*bench); });
}
#else
// Built without LibTorch (MAGIST3R_WITH_TORCH=OFF): the commands are there
// and say so.
void AddVggtCommand(CLI::App& app) {
  for (const char* name : {"vggt", "vggt-bench"}) {
    auto* cmd = app.add_subcommand(name, "VGGT (not available: built without LibTorch)");
    cmd->allow_extras();
    cmd->callback([name] {
      ThrowError("magist3r ", name, ": this binary was built without LibTorch (MAGIST3R_WITH_TORCH=OFF)");
    });
  }
}
#endif

}  // namespace magist3r::cli
