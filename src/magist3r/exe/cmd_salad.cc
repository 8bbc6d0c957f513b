// `magist3r salad`: SALAD (DINOv2 + optimal-transport aggregation) on the
// images of a safetensors file; writes the global descriptors and the
// backbone's patch tokens in the layout of data/salad/parity/dev.safetensors.
// `magist3r salad-bench`: time and peak memory per image.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

#include "magist3r/exe/commands.h"
#include "magist3r/exe/network_cli.h"
#include "magist3r/io/safetensors.h"
#include "magist3r/util/check.h"
#include "magist3r/util/timer.h"
#ifdef MAGIST3R_HAVE_VGGT
#include "magist3r/nn/salad/salad_runner.h"
#endif

namespace magist3r::cli {

#ifdef MAGIST3R_HAVE_VGGT
namespace {

struct SaladArgs {
  SaladRunnerOptions runner;
  std::string input;
  std::string output;
};

struct SaladBenchArgs {
  SaladRunnerOptions runner;
  int images = 8;
  int height = 384;
  int width = 512;
  int repeat = 2;
  BenchOutput output;
};

void AddRunnerOptions(CLI::App* cmd, SaladRunnerOptions& o) {
  cmd->add_option("--config", o.config,
                  "Backbone configuration JSON (embed_dim, depth, num_heads, patch_size, img_size, mlp_ratio, "
                  "resolution; default: DINOv2 ViT-B/14 at 322 px)");
  cmd->add_option("--device", o.device, "Torch device: cpu, cuda, cuda:N")->capture_default_str();
  cmd->add_option("--threads", o.num_threads, "Torch intra-op threads (0 = default)")->capture_default_str();
  cmd->add_option("--batch", o.batch_size, "Images per forward pass (0 = all)")->capture_default_str();
}

void RunSalad(const SaladArgs& args) {
  auto input = SafetensorsFile::Open(args.input);
  const std::vector<std::string> cases = ImageCases(*input, args.input);
  auto runner = SaladRunner::Create(args.runner);
  SafetensorsWriter writer;
  writer.SetMetadata("config", runner->config().ToJson());
  writer.SetMetadata("weights", args.runner.weights);
  for (const auto& c : cases) {
    const std::string name = "in." + c + ".images";
    const TensorView& images = CaseImages(*input, args.input, c, 4096, "N");
    std::vector<float> data = images.ToFloat();
    for (std::size_t i = 0; i < data.size(); ++i) {
      MAGIST3R_REQUIRE(std::isfinite(data[i]) && data[i] >= -1e-3f && data[i] <= 1.001f, args.input, ": '", name,
                       "' value ", i, " is ", data[i], "; images must be in [0, 1]");
    }
    const SaladResult r = runner->Run(data, static_cast<int>(images.shape[0]), static_cast<int>(images.shape[2]),
                                      static_cast<int>(images.shape[3]));
    std::printf("%s: %d images %lldx%lld in %.2f s, descriptor %d, %dx%d tokens of %d\n", c.c_str(), r.num_images,
                static_cast<long long>(images.shape[3]), static_cast<long long>(images.shape[2]), r.seconds,
                r.descriptor_dim, r.grid_w, r.grid_h, r.token_dim);
    writer.AddF32("out." + c + ".descriptor", {r.num_images, r.descriptor_dim}, r.descriptor);
    writer.AddF32("out." + c + ".patch_tokens", {r.num_images, r.grid_h * r.grid_w, r.token_dim}, r.patch_tokens);
  }
  writer.Write(args.output);
  std::printf("wrote %s\n", args.output.c_str());
}

void RunSaladBench(const SaladBenchArgs& args) {
  CheckBenchSizes("--images", args.images, args.height, args.width, args.repeat);
  args.output.Check();
  SaladRunnerOptions o = args.runner;
  o.random_weights = o.weights.empty();
  Timer load_timer;
  auto runner = SaladRunner::Create(o);
  const double load_s = load_timer.Seconds();
  const std::int64_t rss_model = CurrentRssBytes();
  const std::vector<float> images = RandomImages(args.images, args.height, args.width);
  std::printf("salad-bench: %s weights, %lld parameters, device %s, %d images %dx%d -> %d px, descriptor %d\n",
              o.random_weights ? "random" : "loaded", static_cast<long long>(runner->num_parameters()),
              runner->device().c_str(), args.images, args.width, args.height, runner->config().resolution,
              runner->aggregator_sizes().descriptor_dim());
  std::printf("  model ready in %.2f s, RSS %.0f MiB\n", load_s, Mib(rss_model));
  const BenchRuns t = TimeOnDevice(
      o.device, args.repeat, args.output.warmup, [&] { runner->Run(images, args.images, args.height, args.width); },
      [&](double s) { return StrCat(s, " s (", 1000 * s / args.images, " ms per image)"); });
  std::printf("  best %.1f ms per image, mean %.1f ms; peak RSS %.0f MiB (model %.0f MiB)%s\n",
              1000 * t.best / args.images, 1000 * t.mean / args.images, Mib(PeakRssBytes()), Mib(rss_model),
              PeakGpuNote(t).c_str());
  WriteBenchJson(args.output, "salad", o.device, "none", o.num_threads, runner->num_parameters(),
                 StrCat("{\"images\": ", args.images, ", \"height\": ", args.height, ", \"width\": ", args.width,
                        ", \"resolution\": ", runner->config().resolution, "}"),
                 t);
}

}  // namespace

void AddSaladCommand(CLI::App& app) {
  auto args = std::make_shared<SaladArgs>();
  auto* cmd = app.add_subcommand(
      "salad", "Run SALAD on every in.<case>.images [N,3,H,W] of a safetensors file; write out.<case>.descriptor "
               "and out.<case>.patch_tokens");
  cmd->add_option("--weights", args->runner.weights,
                  "SALAD weights (safetensors; convert the released .ckpt with scripts/convert_salad_checkpoint.py)")
      ->required();
  cmd->add_option("--input", args->input, "Input safetensors with in.<case>.images in [0, 1], any size")
      ->required();
  cmd->add_option("--output", args->output, "Output safetensors")->required();
  AddRunnerOptions(cmd, args->runner);
  cmd->callback([args] { RunSalad(*args); });

  auto bench = std::make_shared<SaladBenchArgs>();
  auto* bcmd = app.add_subcommand("salad-bench", "Time and peak memory of SALAD per image (random weights with "
                                                 "the released sizes unless --weights is given)");
  bcmd->add_option("--weights", bench->runner.weights, "SALAD weights (default: random)");
  bcmd->add_option("--images", bench->images, "Images per run")->capture_default_str();
  bcmd->add_option("--height", bench->height, "Input image height (resized to the network's resolution)")
      ->capture_default_str();
  bcmd->add_option("--width", bench->width, "Input image width")->capture_default_str();
  bcmd->add_option("--repeat", bench->repeat, "Timed runs")->capture_default_str();
  AddRunnerOptions(bcmd, bench->runner);
  AddBenchOutputOptions(bcmd, bench->output);
  bcmd->callback([bench] { RunSaladBench(*bench); });
}
#else
// Built without LibTorch (MAGIST3R_WITH_TORCH=OFF): the commands are there and say so.
void AddSaladCommand(CLI::App& app) {
  for (const char* name : {"salad", "salad-bench"}) {
    auto* cmd = app.add_subcommand(name, "SALAD (not available: built without LibTorch)");
    cmd->allow_extras();
    cmd->callback([name] {
      ThrowError("magist3r ", name, ": this binary was built without LibTorch (MAGIST3R_WITH_TORCH=OFF)");
    });
  }
}
#endif

}  // namespace magist3r::cli
