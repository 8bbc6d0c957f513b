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
#include "magist3r/exe/network_cli.h"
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
  BenchOutput output;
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

void RunVggt(const VggtArgs& args) {
  auto input = SafetensorsFile::Open(args.input);
  const std::vector<std::string> cases = ImageCases(*input, args.input);
  auto runner = VggtRunner::Create(args.runner);
  SafetensorsWriter writer;
  writer.SetMetadata("config", runner->config().ToJson());
  writer.SetMetadata("weights", args.runner.weights);
  for (const auto& c : cases) {
    const TensorView& images = CaseImages(*input, args.input, c, 1024, "S");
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
  CheckBenchSizes("--frames", args.frames, args.height, args.width, args.repeat);
  args.output.Check();
  VggtRunnerOptions o = args.runner;
  o.random_weights = o.weights.empty();
  Timer load_timer;
  auto runner = VggtRunner::Create(o);
  const double load_s = load_timer.Seconds();
  const std::int64_t rss_model = CurrentRssBytes();
  const std::vector<float> images = RandomImages(args.frames, args.height, args.width);
  std::printf("vggt-bench: %s weights, %lld parameters, device %s, %d frames %dx%d\n",
              o.random_weights ? "random" : "loaded", static_cast<long long>(runner->num_parameters()),
              runner->device().c_str(), args.frames, args.width, args.height);
  std::printf("  model ready in %.2f s, RSS %.0f MiB\n", load_s, Mib(rss_model));
  const BenchRuns t = TimeOnDevice(
      o.device, args.repeat, args.output.warmup, [&] { runner->RunRaw(images, args.frames, args.height, args.width); },
      [&](double s) { return StrCat(s, " s (", args.frames / s, " frames/s)"); });
  std::printf("  window: best %.2f s, mean %.2f s, %.3f frames/s; peak RSS %.0f MiB (model %.0f MiB)%s\n", t.best,
              t.mean, args.frames / t.best, Mib(PeakRssBytes()), Mib(rss_model), PeakGpuNote(t).c_str());
  WriteBenchJson(args.output, "vggt", o.device, IsCudaDevice(o.device) && o.cuda_bf16_autocast ? "bf16" : "none",
                 o.num_threads, runner->num_parameters(),
                 StrCat("{\"frames\": ", args.frames, ", \"height\": ", args.height, ", \"width\": ", args.width, "}"),
                 t);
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
  bcmd->add_option("--cuda-bf16", bench->runner.cuda_bf16_autocast,
                   "On CUDA, the aggregator under bf16 autocast as the reference runs it (heads in float32); "
                   "false = float32 throughout")
      ->capture_default_str();
  AddRunnerOptions(bcmd, bench->runner);
  AddBenchOutputOptions(bcmd, bench->output);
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
