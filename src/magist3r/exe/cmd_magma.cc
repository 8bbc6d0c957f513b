// `magist3r magma`: MAGMA (the learned merger of MAGiSt3R) on the merges of a
// safetensors file, in the layout of data/magma/parity/dev.safetensors:
// in.<case>.ref_pts [R,res,res,3], src_pts [S,res,res,3], vggt_tokens
// [V,grid^2,vggt_dim], pose_tokens [V,num_pose_tokens,vggt_dim], salad_tokens
// [V,grid^2,salad_dim] (V = R + S, references first) -> out.<case>.pts3d
// [V,res,res,3], conf [V,res,res], pose_enc [V,9].
// `magist3r magma-bench`: time and peak memory per merge.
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
#include "magist3r/nn/magma/magma_runner.h"
#include "magist3r/nn/magma/magma_trainer.h"
#endif

namespace magist3r::cli {

#ifdef MAGIST3R_HAVE_VGGT
namespace {

struct MagmaArgs {
  MagmaRunnerOptions runner;
  std::string input;
  std::string output;
};

struct MagmaBenchArgs {
  MagmaRunnerOptions runner;
  int refs = 6;
  int views = 10;
  int repeat = 2;
  bool train = false;  // time training steps (forward, backward, AdamW) instead
  std::string mixed_precision = "off";  // --train: off or bf16
  BenchOutput output;
};

void AddRunnerOptions(CLI::App* cmd, MagmaRunnerOptions& o) {
  cmd->add_option("--config", o.config,
                  "Configuration JSON (patch, enc_dim, dec_dim, dec_depth, dec_heads, l2w_res, l2w_grid, "
                  "num_pose_tokens, vggt_dim, salad_dim, pose_head.dim_in; default: the released model)");
  cmd->add_option("--device", o.device, "Torch device: cpu, cuda, cuda:N")->capture_default_str();
  cmd->add_option("--threads", o.num_threads, "Torch intra-op threads (0 = default)")->capture_default_str();
}

// One case's tensor, checked against its shape and for finite values.
std::vector<float> CaseTensor(const SafetensorsFile& file, const std::string& path, const std::string& c,
                              const char* key, const std::vector<std::int64_t>& shape, const char* layout) {
  const std::string name = "in." + c + "." + key;
  MAGIST3R_REQUIRE(file.Contains(name), path, ": no tensor '", name, "' (each case needs ref_pts, src_pts, "
                   "vggt_tokens, pose_tokens and salad_tokens)");
  const TensorView& view = file.Get(name);
  MAGIST3R_REQUIRE(view.shape == shape, path, ": '", name, "' must be ", layout, " = ", ShapeToString(shape),
                   ", got ", ShapeToString(view.shape));
  std::vector<float> data = view.ToFloat();
  for (std::size_t i = 0; i < data.size(); ++i)
    MAGIST3R_REQUIRE(std::isfinite(data[i]), path, ": '", name, "' value ", i, " is not finite");
  return data;
}

void RunMagma(const MagmaArgs& args) {
  auto input = SafetensorsFile::Open(args.input);
  const std::vector<std::string> cases = TensorCases(*input, args.input, ".ref_pts");
  auto runner = MagmaRunner::Create(args.runner);
  const MagmaConfig& c = runner->config();
  const std::int64_t res = c.l2w_res, grid = c.num_tokens();
  SafetensorsWriter writer;
  writer.SetMetadata("config", c.ToJson());
  writer.SetMetadata("weights", args.runner.weights);
  for (const auto& name : cases) {
    const std::vector<std::int64_t>& rs = input->Get("in." + name + ".ref_pts").shape;
    const std::string src = "in." + name + ".src_pts";
    MAGIST3R_REQUIRE(input->Contains(src), args.input, ": no tensor '", src, "' for the new views");
    const std::vector<std::int64_t>& ss = input->Get(src).shape;
    MAGIST3R_REQUIRE(rs.size() == 4 && ss.size() == 4 && rs[0] >= 1 && ss[0] >= 1 && rs[0] + ss[0] <= 4096,
                     args.input, ": '", "in.", name, ".ref_pts' and '", src, "' must be [R, ", res, ", ", res,
                     ", 3] and [S, ", res, ", ", res, ", 3] with R, S >= 1 and R + S <= 4096, got ",
                     ShapeToString(rs), " and ", ShapeToString(ss));
    MagmaInput in;
    in.num_refs = static_cast<int>(rs[0]);
    in.num_new = static_cast<int>(ss[0]);
    const std::int64_t v = rs[0] + ss[0];
    in.ref_pts = CaseTensor(*input, args.input, name, "ref_pts", {rs[0], res, res, 3}, "[R, res, res, 3]");
    in.src_pts = CaseTensor(*input, args.input, name, "src_pts", {ss[0], res, res, 3}, "[S, res, res, 3]");
    in.vggt_tokens =
        CaseTensor(*input, args.input, name, "vggt_tokens", {v, grid, c.vggt_dim}, "[R + S, grid^2, vggt_dim]");
    in.pose_tokens = CaseTensor(*input, args.input, name, "pose_tokens", {v, c.num_pose_tokens, c.vggt_dim},
                                "[R + S, num_pose_tokens, vggt_dim]");
    in.salad_tokens =
        CaseTensor(*input, args.input, name, "salad_tokens", {v, grid, c.salad_dim}, "[R + S, grid^2, salad_dim]");
    const MagmaResult r = runner->Run(in);
    std::printf("%s: %d references + %d new views in %.2f s\n", name.c_str(), in.num_refs, in.num_new, r.seconds);
    writer.AddF32("out." + name + ".pts3d", {v, res, res, 3}, r.pts3d);
    writer.AddF32("out." + name + ".conf", {v, res, res}, r.conf);
    writer.AddF32("out." + name + ".pose_enc", {v, 9}, r.pose_enc);
  }
  writer.Write(args.output);
  std::printf("wrote %s\n", args.output.c_str());
}

// n standard normal values.
std::vector<float> NormalValues(std::mt19937& rng, std::size_t n) {
  std::normal_distribution<float> normal;
  std::vector<float> x(n);
  for (float& e : x) e = normal(rng);
  return x;
}

// A merge of standard normal inputs at the configuration's sizes (seeded).
MagmaInput RandomMerge(const MagmaConfig& c, int refs, int views) {
  const std::size_t v = refs + views, res2 = static_cast<std::size_t>(c.l2w_res) * c.l2w_res, grid = c.num_tokens();
  std::mt19937 rng(0);
  auto random = [&](std::size_t n) { return NormalValues(rng, n); };
  MagmaInput in;
  in.num_refs = refs;
  in.num_new = views;
  in.ref_pts = random(refs * res2 * 3);
  in.src_pts = random(views * res2 * 3);
  in.vggt_tokens = random(v * grid * c.vggt_dim);
  in.pose_tokens = random(v * c.num_pose_tokens * c.vggt_dim);
  in.salad_tokens = random(v * grid * c.salad_dim);
  return in;
}

// Training steps on one random merge of the configuration's sizes (a batch of 1).
void RunMagmaTrainBench(const MagmaBenchArgs& args) {
  MagmaTrainOptions o;
  o.config = args.runner.config;
  o.device = args.runner.device;
  o.num_threads = args.runner.num_threads;
  o.warmup_steps = 0;
  o.mixed_precision = args.mixed_precision;
  Timer load_timer;
  auto trainer = MagmaTrainer::Create(o);
  const double load_s = load_timer.Seconds();
  const std::int64_t rss_model = CurrentRssBytes();
  const MagmaConfig& c = trainer->config();
  const int v = args.refs + args.views, res = c.l2w_res;
  const std::size_t px = static_cast<std::size_t>(res) * res;
  const MagmaInput merge = RandomMerge(c, args.refs, args.views);
  MagmaTrainSample s;
  s.num_refs = args.refs;
  s.num_new = args.views;
  s.res = res;
  s.origin = "magma-bench --train";
  s.ref_pts = merge.ref_pts;
  s.src_pts = merge.src_pts;
  s.vggt_tokens = merge.vggt_tokens;
  s.pose_tokens = merge.pose_tokens;
  s.salad_tokens = merge.salad_tokens;
  std::mt19937 rng(1);
  auto random = [&](std::size_t n) { return NormalValues(rng, n); };
  s.gt_cam_pts = random(v * px * 3);
  for (std::size_t i = 2; i < s.gt_cam_pts.size(); i += 3) s.gt_cam_pts[i] = 2.0f + std::abs(s.gt_cam_pts[i]);
  s.gt_pts = s.gt_cam_pts;
  s.gt_valid.assign(v * px, 1);
  for (int k = 0; k < v; ++k) {
    const float eye[16] = {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1};
    s.gt_c2w.insert(s.gt_c2w.end(), eye, eye + 16);
    const float K[9] = {static_cast<float>(res), 0, res / 2.0f, 0, static_cast<float>(res), res / 2.0f, 0, 0, 1};
    s.gt_intrinsics.insert(s.gt_intrinsics.end(), K, K + 9);
  }
  std::printf("magma-bench --train: %lld parameters, device %s, mixed precision %s, one merge of %d references + %d "
              "new views per step\n",
              static_cast<long long>(trainer->num_parameters()), o.device.c_str(), o.mixed_precision.c_str(), args.refs,
              args.views);
  std::printf("  model and optimiser ready in %.2f s, RSS %.0f MiB\n", load_s, Mib(rss_model));
  const BenchRuns t = TimeRuns(
      args.repeat, [&] { trainer->Step({&s}); }, [&](double x) { return StrCat(x, " s per training step"); });
  std::printf("  best %.2f s per step, mean %.2f s; peak RSS %.0f MiB (model %.0f MiB)\n", t.best, t.mean,
              Mib(PeakRssBytes()), Mib(rss_model));
}

void RunMagmaBench(const MagmaBenchArgs& args) {
  MAGIST3R_REQUIRE(args.refs >= 1 && args.refs <= 64, "--refs must be in [1, 64], got ", args.refs);
  MAGIST3R_REQUIRE(args.views >= 1 && args.views <= 64, "--views must be in [1, 64], got ", args.views);
  MAGIST3R_REQUIRE(args.repeat >= 1 && args.repeat <= 100, "--repeat must be in [1, 100], got ", args.repeat);
  args.output.Check();
  if (args.train) {
    MAGIST3R_REQUIRE(args.runner.weights.empty(), "magma-bench --train starts from random weights (no --weights)");
    RunMagmaTrainBench(args);
    return;
  }
  MagmaRunnerOptions o = args.runner;
  o.random_weights = o.weights.empty();
  Timer load_timer;
  auto runner = MagmaRunner::Create(o);
  const double load_s = load_timer.Seconds();
  const std::int64_t rss_model = CurrentRssBytes();
  const MagmaConfig& c = runner->config();
  const MagmaInput in = RandomMerge(c, args.refs, args.views);
  std::printf("magma-bench: %s weights, %lld parameters, device %s, %d references + %d new views\n",
              o.random_weights ? "random" : "loaded", static_cast<long long>(runner->num_parameters()),
              runner->device().c_str(), args.refs, args.views);
  std::printf("  model ready in %.2f s, RSS %.0f MiB\n", load_s, Mib(rss_model));
  const BenchRuns t = TimeOnDevice(
      o.device, args.repeat, args.output.warmup, [&] { runner->Run(in); },
      [&](double s) { return StrCat(s, " s per merge"); });
  std::printf("  best %.2f s per merge, mean %.2f s; peak RSS %.0f MiB (model %.0f MiB)%s\n", t.best, t.mean,
              Mib(PeakRssBytes()), Mib(rss_model), PeakGpuNote(t).c_str());
  WriteBenchJson(args.output, "magma", o.device, "none", o.num_threads, runner->num_parameters(),
                 StrCat("{\"refs\": ", args.refs, ", \"views\": ", args.views, ", \"resolution\": ", c.l2w_res, "}"),
                 t);
}

}  // namespace

void AddMagmaCommand(CLI::App& app) {
  auto args = std::make_shared<MagmaArgs>();
  auto* cmd = app.add_subcommand(
      "magma", "Run MAGMA on every merge in.<case>.{ref_pts,src_pts,vggt_tokens,pose_tokens,salad_tokens} of a "
               "safetensors file; write out.<case>.pts3d, conf and pose_enc");
  cmd->add_option("--weights", args->runner.weights,
                  "MAGMA weights (safetensors; convert magist3r.pth with scripts/convert_magma_checkpoint.py)")
      ->required();
  cmd->add_option("--input", args->input, "Input safetensors (references first in the token tensors)")->required();
  cmd->add_option("--output", args->output, "Output safetensors")->required();
  AddRunnerOptions(cmd, args->runner);
  cmd->callback([args] { RunMagma(*args); });

  auto bench = std::make_shared<MagmaBenchArgs>();
  auto* bcmd = app.add_subcommand("magma-bench", "Time and peak memory of MAGMA per merge (random weights with "
                                                 "the released sizes unless --weights is given)");
  bcmd->add_option("--weights", bench->runner.weights, "MAGMA weights (default: random)");
  bcmd->add_option("--refs", bench->refs, "Reference views per merge")->capture_default_str();
  bcmd->add_option("--views", bench->views, "New views per merge")->capture_default_str();
  bcmd->add_option("--repeat", bench->repeat, "Timed runs")->capture_default_str();
  bcmd->add_flag("--train", bench->train, "Time training steps (forward, backward, AdamW) on one random merge");
  bcmd->add_option("--mixed-precision", bench->mixed_precision, "--train: off (float32) or bf16 autocast")
      ->capture_default_str();
  AddRunnerOptions(bcmd, bench->runner);
  AddBenchOutputOptions(bcmd, bench->output);
  bcmd->callback([bench] { RunMagmaBench(*bench); });
}
#else
// Built without LibTorch (MAGIST3R_WITH_TORCH=OFF): the commands are there and say so.
void AddMagmaCommand(CLI::App& app) {
  for (const char* name : {"magma", "magma-bench"}) {
    auto* cmd = app.add_subcommand(name, "MAGMA (not available: built without LibTorch)");
    cmd->allow_extras();
    cmd->callback([name] {
      ThrowError("magist3r ", name, ": this binary was built without LibTorch (MAGIST3R_WITH_TORCH=OFF)");
    });
  }
}
#endif

}  // namespace magist3r::cli
