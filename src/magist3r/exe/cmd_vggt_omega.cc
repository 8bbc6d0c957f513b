// `magist3r vggt-omega`: the VGGT-Omega network on the images of a safetensors
// file, every output written as out.<case>.<name> (the layout of
// data/vggt_omega/parity/dev.safetensors), so that parity can be checked on
// new vectors without a rebuild; with --preprocess, the reference image
// preprocessing (load_and_preprocess_images) of image files as out.preprocess.
// `magist3r vggt-omega-bench`: time and peak memory of one window.
#include <cstdio>
#include <filesystem>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

#include "magist3r/exe/commands.h"
#include "magist3r/util/check.h"

#ifdef MAGIST3R_HAVE_VGGT
#ifndef MAGIST3R_NETWORKS_ONLY
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#endif

#include "magist3r/exe/network_cli.h"
#include "magist3r/io/safetensors.h"
#include "magist3r/nn/vggt_omega/vggt_omega_runner.h"
#include "magist3r/util/timer.h"
#endif

namespace magist3r::cli {

#ifdef MAGIST3R_HAVE_VGGT
namespace {

struct OmegaArgs {
  VggtOmegaRunnerOptions runner;
  std::string input;
  std::string output;
  std::vector<std::string> preprocess;
  std::string mode = "balanced";
  int resolution = 512;
};

struct OmegaBenchArgs {
  VggtOmegaRunnerOptions runner;
  int frames = 10;
  int height = 368;  // a 4:3 frame in the pipeline's balanced 416 mode
  int width = 480;
  int repeat = 1;
  BenchOutput output;
};

void AddRunnerOptions(CLI::App* cmd, VggtOmegaRunnerOptions& o) {
  cmd->add_option("--config", o.config,
                  "VGGT-Omega configuration JSON, keys = the reference constructors' arguments (default: the "
                  "released 1B model)");
  cmd->add_option("--device", o.device, "Torch device: cpu, cuda, cuda:N")->capture_default_str();
  cmd->add_option("--threads", o.num_threads, "Torch intra-op threads (0 = default)")->capture_default_str();
  cmd->add_option("--frames-chunk", o.frames_chunk_size, "Frames per dense-head chunk (0 = all)")
      ->capture_default_str();
  cmd->add_option("--attention-mib", o.attention_chunk_mib, "Attention-score budget in MiB")->capture_default_str();
}

// An image file as 8-bit 1, 3 or 4 channels in RGB(A) order (alpha kept: the
// reference composites RGBA on white). Decoded by OpenCV, not PIL: PNG is
// byte-identical; JPEG decoders may differ by a level here and there (not
// tested); a palette PNG with transparency comes out as RGBA here and is
// composited, where PIL's "P" mode would drop the transparency.
Image<std::uint8_t> ReadImageWithAlpha(const std::string& path) {
  MAGIST3R_REQUIRE(std::filesystem::is_regular_file(path), "--preprocess: image file not found: ", path);
#ifdef MAGIST3R_NETWORKS_ONLY
  ThrowError("--preprocess: this networks-only build (MAGIST3R_NETWORKS_ONLY) has no image decoder; use the full "
             "build for ", path);
#else
  cv::Mat m = cv::imread(path, cv::IMREAD_UNCHANGED);
  MAGIST3R_REQUIRE(!m.empty(), "--preprocess: ", path, " is not an image OpenCV can decode");
  MAGIST3R_REQUIRE(m.depth() == CV_8U, "--preprocess: ", path, " has ", m.elemSize1() * 8,
                   "-bit channels; only 8-bit images are supported");
  if (m.channels() == 2) {  // grey + alpha: PIL's convert("RGB") drops the alpha (no compositing)
    cv::Mat grey;
    cv::extractChannel(m, grey, 0);
    m = grey;
  }
  const int ch = m.channels();
  MAGIST3R_REQUIRE(ch == 1 || ch == 3 || ch == 4, "--preprocess: ", path, " has ", ch,
                   " channels; 1 to 4 are supported");
  cv::Mat rgb;
  if (ch == 3) {
    cv::cvtColor(m, rgb, cv::COLOR_BGR2RGB);
  } else if (ch == 4) {
    cv::cvtColor(m, rgb, cv::COLOR_BGRA2RGBA);
  } else {
    rgb = m;
  }
  Image<std::uint8_t> out(rgb.cols, rgb.rows, ch);
  for (int y = 0; y < rgb.rows; ++y) std::copy_n(rgb.ptr<std::uint8_t>(y), rgb.cols * ch, out.row(y));
  return out;
#endif
}

void RunPreprocess(const OmegaArgs& args) {
  MAGIST3R_REQUIRE(args.input.empty(), "vggt-omega: --preprocess and --input are exclusive");
  const VggtOmegaPreprocessMode mode = ParseVggtOmegaPreprocessMode(args.mode);
  const int patch =
      args.runner.config.empty() ? 16 : VggtOmegaConfig::FromFile(args.runner.config).patch_size;
  MAGIST3R_REQUIRE(args.resolution > 0 && args.resolution % patch == 0 && args.resolution <= 8192,
                   "--resolution must be a positive multiple of the patch size ", patch, " (at most 8192), got ",
                   args.resolution);
  std::vector<Image<std::uint8_t>> images;
  for (const auto& path : args.preprocess) images.push_back(ReadImageWithAlpha(path));
  const VggtInputBatch batch = PreprocessBatchForVggtOmega(images, mode, args.resolution, patch);
  SafetensorsWriter writer;
  writer.SetMetadata("mode", args.mode);
  writer.SetMetadata("resolution", std::to_string(args.resolution));
  writer.AddF32("out.preprocess", {batch.frames, 3, batch.height, batch.width}, batch.data);
  writer.Write(args.output);
  std::printf("%d images -> [%d, 3, %d, %d] (%s, %d); wrote %s\n", batch.frames, batch.frames, batch.height,
              batch.width, args.mode.c_str(), args.resolution, args.output.c_str());
}

void RunOmega(const OmegaArgs& args) {
  MAGIST3R_REQUIRE(!args.output.empty(), "vggt-omega: --output is required");
  if (!args.preprocess.empty()) return RunPreprocess(args);
  MAGIST3R_REQUIRE(!args.input.empty(), "vggt-omega: --input is required (or --preprocess FILES...)");
  auto input = SafetensorsFile::Open(args.input);
  const std::vector<std::string> cases = ImageCases(*input, args.input);
  auto runner = VggtOmegaRunner::Create(args.runner);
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
                static_cast<long long>(images.shape[3]), static_cast<long long>(images.shape[2]), timer.Seconds());
    for (const auto& t : outputs) writer.AddF32("out." + c + "." + t.name, t.shape, t.data);
  }
  writer.Write(args.output);
  std::printf("wrote %s\n", args.output.c_str());
}

void RunBench(const OmegaBenchArgs& args) {
  CheckBenchSizes("--frames", args.frames, args.height, args.width, args.repeat);
  args.output.Check();
  VggtOmegaRunnerOptions o = args.runner;
  o.random_weights = o.weights.empty();
  Timer load_timer;
  auto runner = VggtOmegaRunner::Create(o);
  const double load_s = load_timer.Seconds();
  const std::int64_t rss_model = CurrentRssBytes();
  const std::vector<float> images = RandomImages(args.frames, args.height, args.width);
  std::printf("vggt-omega-bench: %s weights, %lld parameters, device %s, %d frames %dx%d\n",
              o.random_weights ? "random" : "loaded", static_cast<long long>(runner->num_parameters()),
              runner->device().c_str(), args.frames, args.width, args.height);
  std::printf("  model ready in %.2f s, RSS %.0f MiB\n", load_s, Mib(rss_model));
  const BenchRuns t = TimeOnDevice(
      o.device, args.repeat, args.output.warmup, [&] { runner->RunRaw(images, args.frames, args.height, args.width); },
      [&](double s) { return StrCat(s, " s (", args.frames / s, " frames/s)"); });
  std::printf("  window: best %.2f s, mean %.2f s, %.3f frames/s; peak RSS %.0f MiB (model %.0f MiB)%s\n", t.best,
              t.mean, args.frames / t.best, Mib(PeakRssBytes()), Mib(rss_model), PeakGpuNote(t).c_str());
  WriteBenchJson(args.output, "vggt-omega", o.device,
                 IsCudaDevice(o.device) && o.cuda_bf16_autocast ? "bf16" : "none", o.num_threads,
                 runner->num_parameters(),
                 StrCat("{\"frames\": ", args.frames, ", \"height\": ", args.height, ", \"width\": ", args.width, "}"),
                 t);
}

}  // namespace

void AddVggtOmegaCommand(CLI::App& app) {
  auto args = std::make_shared<OmegaArgs>();
  auto* cmd = app.add_subcommand(
      "vggt-omega",
      "Run VGGT-Omega on every in.<case>.images [S,3,H,W] of a safetensors file and write out.<case>.*; or, "
      "with --preprocess, write the reference preprocessing of image files as out.preprocess");
  cmd->add_option("--weights", args->runner.weights,
                  "VGGT-Omega weights (safetensors; convert vggt_omega_1b_416_reproduce.pt with "
                  "scripts/convert_vggt_omega_checkpoint.py)");
  cmd->add_option("--input", args->input, "Input safetensors with in.<case>.images in [0, 1]");
  cmd->add_option("--output", args->output, "Output safetensors")->required();
  cmd->add_option("--preprocess", args->preprocess, "Image files to preprocess (instead of running the network)");
  cmd->add_option("--mode", args->mode, "Preprocess mode: balanced or max_size")->capture_default_str();
  cmd->add_option("--resolution", args->resolution, "Preprocess resolution (416 in the MAGiSt3R pipeline)")
      ->capture_default_str();
  AddRunnerOptions(cmd, args->runner);
  cmd->callback([args] { RunOmega(*args); });

  auto bench = std::make_shared<OmegaBenchArgs>();
  auto* bcmd = app.add_subcommand("vggt-omega-bench", "Time and peak memory of VGGT-Omega on one window (random "
                                                      "weights unless --weights is given)");
  bcmd->add_option("--weights", bench->runner.weights, "VGGT-Omega weights (default: random)");
  bcmd->add_option("--frames", bench->frames, "Frames per window")->capture_default_str();
  bcmd->add_option("--height", bench->height, "Image height (multiple of the patch size)")->capture_default_str();
  bcmd->add_option("--width", bench->width, "Image width (multiple of the patch size)")->capture_default_str();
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
// Built without LibTorch (MAGIST3R_WITH_TORCH=OFF): the commands are there and say so.
void AddVggtOmegaCommand(CLI::App& app) {
  for (const char* name : {"vggt-omega", "vggt-omega-bench"}) {
    auto* cmd = app.add_subcommand(name, "VGGT-Omega (not available: built without LibTorch)");
    cmd->allow_extras();
    cmd->callback([name] {
      ThrowError("magist3r ", name, ": this binary was built without LibTorch (MAGIST3R_WITH_TORCH=OFF)");
    });
  }
}
#endif

}  // namespace magist3r::cli
