// `magist3r train-magma`: trains MAGMA (nn/magma/magma_trainer.h) on merges
// drawn from datasets with depth and ground-truth poses (training/
// magma_samples.h): point maps from the simulated source, tokens from frozen
// VGGT-Omega and SALAD (the backbones' checkpoints; magma-tiny uses the small
// random ones of data/*/parity). Writes to --out:
//   scenes/scene_<seed>/    generated scenes (--generate), written once
//   checkpoint.safetensors  model and optimiser state, for --resume
//   magma.safetensors       the weights alone (the release's names; loads with
//                           --magma-weights / magist3r magma --weights)
//   train.json              options, the loss of every step, validations
//   report.html             loss curves
//   vggt_omega.safetensors,  the backbones with their last blocks trained
//   salad.safetensors        (--train-vggt-omega-blocks, --train-salad-blocks)
#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>
#include <numeric>
#include <random>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "magist3r/exe/commands.h"
#include "magist3r/util/check.h"
#include "magist3r/util/timer.h"
#ifdef MAGIST3R_HAVE_VGGT
#include "magist3r/eval/report.h"
#include "magist3r/frontend/simulated_source.h"
#include "magist3r/io/dataset.h"
#include "magist3r/nn/magma/magma_backbones.h"
#include "magist3r/nn/magma/magma_runner.h"
#include "magist3r/nn/magma/magma_trainer.h"
#include "magist3r/official/backbone_features.h"
#include "magist3r/official/point_map_features.h"
#include "magist3r/synthetic/simulate.h"
#include "magist3r/training/magma_samples.h"
#include "magist3r/util/progress.h"
#endif

namespace magist3r::cli {

#ifdef MAGIST3R_HAVE_VGGT
namespace {

namespace fs = std::filesystem;

struct TrainArgs {
  std::string out;
  MagmaTrainOptions train;
  MagmaBackbonesOptions backbones;
  int resolution = 224;  // backbones' input
  std::vector<std::string> data, val_data;
  int generate = 0, val_generate = 0;
  std::uint64_t scene_seed = 100, val_scene_seed = 900;
  int scene_frames = 300, scene_size = 224;
  std::string regime = "multi-agent";
  int refs = 10, views = 10;
  int samples_per_agent = 30, val_samples_per_agent = 8;
  double min_covisibility = 0.2;
  std::string sim_preset = "vggt-like";
  int batch = 5;
  int val_every = 100, checkpoint_every = 100;
  bool resume = false;
  bool quiet = false;
};

// A generated scene (replica-like, square images) for training, written once.
std::string GenerateScene(const std::string& dir, std::uint64_t seed, int frames, int size, bool quiet) {
  synthetic::SimulateOptions o;
  synthetic::ApplyPreset("replica-like", &o);
  o.width = o.height = size;
  o.focal = 0;
  o.hfov_deg = 90;
  o.scene.seed = o.trajectory.seed = seed;
  o.trajectory.num_frames = frames;
  o.progress = !quiet;
  synthetic::SimulateDataset(o, dir);
  return dir;
}

struct Pool {
  std::vector<MagmaTrainSample> samples;
  std::vector<std::string> sources;
};

// Samples of every agent of every dataset.
void AddSamples(const std::vector<std::string>& datasets, const TrainArgs& a, MagmaBackbones& backbones,
                int per_agent, std::uint64_t seed, const std::string& label, Pool* pool) {
  training::MagmaSampleOptions so;
  so.regime = training::ParseMagmaRegime(a.regime);
  so.num_refs = a.refs;
  so.num_new = a.views;
  so.min_covisibility = a.min_covisibility;
  so.res = a.backbones.l2w_res;
  so.Check();
  ProgressBar bar(label, 0, !a.quiet);
  for (std::size_t d = 0; d < datasets.size(); ++d) {
    auto dataset = OpenDataset(datasets[d]);
    for (std::size_t k = 0; k < dataset->agents.size(); ++k) {
      const AgentSequence& seq = *dataset->agents[k];
      const training::SequenceGroundTruth gt(seq, so.res);
      SimulatedSourceOptions sim = SimulatedSourceOptions::Preset(a.sim_preset, "--sim-preset");
      sim.width = 0;
      sim.seed = seed + 7919 * d + k;
      SimulatedSource simulated(sim);
      official::PointMapFeatureSource points(simulated, seq, so.res, official::TokenSizes{}, false);
      points.LeaveMissingTokensEmpty();
      official::BackbonesFeatureSource tokens(backbones, seq, a.resolution, so.res);
      official::BackboneTokensSource source(points, tokens);
      std::vector<MagmaTrainSample> s = training::MakeMagmaSamples(seq, gt, source, so, per_agent,
                                                                   seed * 1000003 + d * 101 + k, [&] { bar.Tick(); });
      if (static_cast<int>(s.size()) < per_agent)
        std::fprintf(stderr, "warning: %s agent %s: %zu of %d samples (too few co-visible references)\n",
                     datasets[d].c_str(), seq.name().c_str(), s.size(), per_agent);
      for (auto& x : s) {
        pool->sources.push_back(datasets[d]);
        pool->samples.push_back(std::move(x));
      }
    }
  }
  bar.Finish();
}

// The samples of step `step`: epochs of seeded permutations of the pool.
std::vector<const MagmaTrainSample*> BatchOf(const Pool& pool, int step, int batch, std::uint64_t seed) {
  const std::size_t n = pool.samples.size();
  std::vector<const MagmaTrainSample*> out;
  for (int b = 0; b < batch; ++b) {
    const std::size_t i = static_cast<std::size_t>(step) * batch + b, epoch = i / n;
    std::vector<std::size_t> perm(n);
    std::iota(perm.begin(), perm.end(), 0);
    std::mt19937_64 rng(seed * 0x9e3779b97f4a7c15ULL + epoch);
    std::shuffle(perm.begin(), perm.end(), rng);
    out.push_back(&pool.samples[perm[i % n]]);
  }
  return out;
}

nlohmann::json LossJson(int step, const MagmaLossValues& v) {
  return {{"step", step}, {"total", v.total}, {"reg", v.reg}, {"pose", v.pose}, {"geo", v.geo},
          {"grad_norm", v.grad_norm}, {"lr", v.lr}};
}

void WriteReport(const std::string& path, const nlohmann::json& log) {
  std::vector<SvgSeries> train, val;
  const char* colours[] = {"#1f77b4", "#d62728", "#2ca02c", "#9467bd"};
  const char* keys[] = {"total", "reg", "pose", "geo"};
  for (int k = 0; k < 4; ++k) {
    SvgSeries t{std::string("train ") + keys[k], colours[k], false, {}};
    SvgSeries v{std::string("validation ") + keys[k], colours[k], true, {}};
    // Training losses averaged over blocks of steps, so the curve is readable.
    const auto& steps = log["steps"];
    const std::size_t block = std::max<std::size_t>(1, steps.size() / 200);
    for (std::size_t i = 0; i + block <= steps.size(); i += block) {
      double sum = 0;
      for (std::size_t j = i; j < i + block; ++j) sum += steps[j][keys[k]].get<double>();
      t.points.emplace_back(steps[i + block - 1]["step"].get<double>(), sum / block);
    }
    for (const auto& e : log["validation"]) v.points.emplace_back(e["step"].get<double>(), e[keys[k]].get<double>());
    train.push_back(t);
    val.push_back(v);
  }
  std::vector<SvgSeries> all = train;
  all.insert(all.end(), val.begin(), val.end());
  std::ofstream f(path);
  MAGIST3R_REQUIRE(f.good(), "cannot write ", path);
  f << "<!DOCTYPE html><html><head><meta charset=\"utf-8\"><title>MAGMA training</title></head><body>\n"
    << "<h1>MAGMA training</h1>\n<p>" << log["steps"].size() << " steps; the loss is w_reg L_reg + w_pose L_pose + "
    << "w_geo L_geo (docs: nn/magma/magma_trainer.h). Solid: training (block means), dashed: validation.</p>\n"
    << SvgLinePlot(all, "losses", "step", "loss", false, 900, 520) << "\n<h2>Options</h2><pre>"
    << log["options"].dump(2) << "</pre></body></html>\n";
}

void RunTrain(TrainArgs a) {
  MAGIST3R_REQUIRE(!a.out.empty(), "--out is required");
  MAGIST3R_REQUIRE(a.batch >= 1 && a.batch <= 1024, "--batch must be in [1, 1024], got ", a.batch);
  MAGIST3R_REQUIRE(a.val_every >= 1 && a.checkpoint_every >= 1, "--val-every and --checkpoint-every must be >= 1");
  MAGIST3R_REQUIRE(a.samples_per_agent >= 1 && a.val_samples_per_agent >= 0,
                   "--samples-per-agent must be >= 1 and --val-samples-per-agent >= 0");
  MAGIST3R_REQUIRE(a.generate >= 0 && a.generate <= 1000 && a.val_generate >= 0 && a.val_generate <= 1000,
                   "--generate and --val-generate must be in [0, 1000]");
  MAGIST3R_REQUIRE(!a.data.empty() || a.generate > 0, "no training data: give --data DIR ... or --generate N");
  training::ParseMagmaRegime(a.regime);  // before any scene is generated
  MAGIST3R_REQUIRE(a.scene_frames >= 2 * (a.refs + a.views) && a.scene_size >= a.resolution / 2,
                   "--scene-frames must be >= 2 (refs + views) and --scene-size >= half the backbone resolution");
  MAGIST3R_REQUIRE(a.resolution % 16 == 0 && a.resolution >= 32, "--backbone-resolution must be a multiple of 16 "
                   "(VGGT-Omega's patch) and >= 32, got ", a.resolution);
  a.train.vggt_omega_weights = a.backbones.vggt_omega_weights;
  a.train.vggt_omega_config = a.backbones.vggt_omega_config;
  a.train.salad_weights = a.backbones.salad_weights;
  a.train.salad_config = a.backbones.salad_config;
  a.train.Check();
  // The samples keep the tokens that enter the blocks trained.
  a.backbones.tail_vggt_omega_blocks = a.train.train_vggt_omega_blocks;
  a.backbones.tail_salad_blocks = a.train.train_salad_blocks;
  const MagmaConfig config = a.train.config.empty() ? MagmaConfig{} : MagmaConfig::FromFile(a.train.config);
  a.backbones.l2w_res = config.l2w_res;
  a.backbones.l2w_grid = config.l2w_grid;
  a.backbones.device = a.train.device;
  a.backbones.num_threads = a.train.num_threads;
  const std::string ckpt = a.out + "/checkpoint.safetensors", log_path = a.out + "/train.json";
  if (a.resume) {
    MAGIST3R_REQUIRE(fs::exists(ckpt), "--resume: no checkpoint in ", a.out, " (", ckpt, ")");
  } else {
    MAGIST3R_REQUIRE(!fs::exists(ckpt), a.out, " already holds a training run (", ckpt,
                     "); pass --resume to continue it or choose another --out");
  }
  fs::create_directories(a.out);

  Timer total;
  // The backbones first: a bad weights file or block count is named before any scene is generated.
  auto backbones = MagmaBackbones::Create(a.backbones);
  for (int i = 0; i < a.generate; ++i)
    a.data.push_back(GenerateScene(a.out + "/scenes/scene_" + std::to_string(a.scene_seed + i), a.scene_seed + i,
                                   a.scene_frames, a.scene_size, a.quiet));
  for (int i = 0; i < a.val_generate; ++i)
    a.val_data.push_back(GenerateScene(a.out + "/scenes/scene_" + std::to_string(a.val_scene_seed + i),
                                       a.val_scene_seed + i, a.scene_frames, a.scene_size, a.quiet));
  Pool train, val;
  AddSamples(a.data, a, *backbones, a.samples_per_agent, a.train.seed, "training merges", &train);
  if (!a.val_data.empty() && a.val_samples_per_agent > 0)
    AddSamples(a.val_data, a, *backbones, a.val_samples_per_agent, a.train.seed + 1, "validation merges", &val);
  MAGIST3R_REQUIRE(!train.samples.empty(), "no training merge could be drawn from the data (every window's best "
                   "reference sees less than --min-covisibility ", a.min_covisibility, ")");
  const double prep_s = total.Seconds();

  std::unique_ptr<MagmaTrainer> trainer =
      a.resume ? MagmaTrainer::Resume(ckpt, a.train) : MagmaTrainer::Create(a.train);
  nlohmann::json log;
  if (a.resume && fs::exists(log_path)) {
    std::ifstream in(log_path);
    try {
      log = nlohmann::json::parse(in);
    } catch (const std::exception& e) {
      ThrowError(log_path, ": not valid JSON (", e.what(), ")");
    }
    // Keep what the checkpoint had reached; later steps are taken again.
    nlohmann::json kept = nlohmann::json::array(), kept_val = nlohmann::json::array();
    for (const auto& e : log["steps"])
      if (e["step"].get<int>() < trainer->step()) kept.push_back(e);
    for (const auto& e : log["validation"])
      if (e["step"].get<int>() <= trainer->step()) kept_val.push_back(e);
    log["steps"] = kept;
    log["validation"] = kept_val;
  } else {
    log["steps"] = nlohmann::json::array();
    log["validation"] = nlohmann::json::array();
  }
  log["options"] = {{"config", config.ToJson()}, {"regime", a.regime}, {"refs", a.refs}, {"views", a.views},
                    {"batch", a.batch}, {"steps", a.train.total_steps}, {"lr", a.train.lr},
                    {"warmup", a.train.warmup_steps}, {"min_lr_ratio", a.train.min_lr_ratio},
                    {"weight_decay", a.train.weight_decay}, {"clip_grad", a.train.clip_grad_norm},
                    {"beta", a.train.beta}, {"w_reg", a.train.w_reg}, {"w_pose", a.train.w_pose},
                    {"w_geo", a.train.w_geo}, {"seed", a.train.seed}, {"sim_preset", a.sim_preset},
                    {"data", a.data}, {"val_data", a.val_data}, {"train_samples", train.samples.size()},
                    {"val_samples", val.samples.size()}, {"backbone_resolution", a.resolution},
                    {"vggt_omega_weights", a.backbones.vggt_omega_weights},
                    {"salad_weights", a.backbones.salad_weights},
                    {"world_size", a.train.data_parallel.world_size},
                    {"mixed_precision", a.train.mixed_precision},
                    {"train_vggt_omega_blocks", a.train.train_vggt_omega_blocks},
                    {"train_salad_blocks", a.train.train_salad_blocks}};
  std::printf("train-magma: %lld parameters, %zu training and %zu validation merges (%.0f s to prepare), steps %d..%d\n",
              static_cast<long long>(trainer->num_parameters() + trainer->num_trained_backbone_parameters()),
              train.samples.size(), val.samples.size(), prep_s, trainer->step(), a.train.total_steps);
  if (trainer->TrainsBackbones())
    std::printf("train-magma: of them %lld in the backbones' last blocks (VGGT-Omega %d, SALAD %d)\n",
                static_cast<long long>(trainer->num_trained_backbone_parameters()), a.train.train_vggt_omega_blocks,
                a.train.train_salad_blocks);
  if (a.train.data_parallel.world_size > 1)
    std::printf("train-magma: rank %d of %d (c10d Gloo, master %s): %d of every %d merges of a batch here\n",
                a.train.data_parallel.rank, a.train.data_parallel.world_size, a.train.data_parallel.master.c_str(),
                (a.batch + a.train.data_parallel.world_size - 1 - a.train.data_parallel.rank) /
                    a.train.data_parallel.world_size,
                a.batch);
  std::vector<const MagmaTrainSample*> val_ptrs;
  for (const auto& s : val.samples) val_ptrs.push_back(&s);
  auto validate = [&] {
    if (val_ptrs.empty()) return;
    MagmaLossValues v = trainer->Evaluate(val_ptrs);
    log["validation"].push_back(LossJson(trainer->step(), v));
  };
  auto save = [&] {
    trainer->SaveCheckpoint(ckpt);
    trainer->SaveWeights(a.out + "/magma.safetensors");
    if (trainer->TrainsBackbones())
      trainer->SaveBackbones(a.out + "/vggt_omega.safetensors", a.out + "/salad.safetensors");
    std::ofstream f(log_path);
    f << log.dump(1) << "\n";
    WriteReport(a.out + "/report.html", log);
  };
  if (trainer->step() == 0) validate();
  Timer timer;
  const int first = trainer->step();
  // Data-parallel: every rank computes its share of each batch and writes the
  // same weights into its own --out; rank 0 alone shows progress.
  const bool show = !a.quiet && a.train.data_parallel.rank == 0;
  ProgressBar bar("train-magma", static_cast<std::size_t>(std::max(0, a.train.total_steps - first)), show);
  MagmaLossValues last;
  while (trainer->step() < a.train.total_steps) {
    const int step = trainer->step();
    last = trainer->Step(BatchOf(train, step, a.batch, a.train.seed));
    log["steps"].push_back(LossJson(step, last));
    bar.Tick();
    if (trainer->step() % a.val_every == 0) validate();
    if (trainer->step() % a.checkpoint_every == 0) save();
  }
  bar.Finish();
  if (log["validation"].empty() || log["validation"].back()["step"].get<int>() != trainer->step()) validate();
  save();
  const int done = trainer->step() - first;
  std::printf("train-magma: %d steps in %.0f s (%.2f s per step of %d merges); last training loss %.4f "
              "(reg %.4f, pose %.4f, geo %.4f)\n",
              done, timer.Seconds(), done ? timer.Seconds() / done : 0.0, a.batch, last.total, last.reg, last.pose,
              last.geo);
  if (!log["validation"].empty()) {
    const auto& v0 = log["validation"].front();
    const auto& v1 = log["validation"].back();
    std::printf("  validation loss %.4f at step %d -> %.4f at step %d\n", v0["total"].get<double>(),
                v0["step"].get<int>(), v1["total"].get<double>(), v1["step"].get<int>());
  }
  std::printf("  wrote %s/{magma.safetensors, checkpoint.safetensors, train.json, report.html}\n", a.out.c_str());
  if (a.train.train_vggt_omega_blocks > 0)
    std::printf("  and %s/vggt_omega.safetensors (its last %d aggregator blocks trained)\n", a.out.c_str(),
                a.train.train_vggt_omega_blocks);
  if (a.train.train_salad_blocks > 0)
    std::printf("  and %s/salad.safetensors (its last %d DINOv2 blocks trained)\n", a.out.c_str(),
                a.train.train_salad_blocks);
}

double MedianOf(std::vector<double> v) {
  if (v.empty()) return std::nan("");
  std::sort(v.begin(), v.end());
  return v.size() % 2 ? v[v.size() / 2] : 0.5 * (v[v.size() / 2 - 1] + v[v.size() / 2]);
}

// `magist3r magma-eval`: MAGMA weights on merges of held-out data.
void RunMagmaEval(TrainArgs a, const std::string& weights, const std::string& out_json) {
  MAGIST3R_REQUIRE(!a.data.empty() || a.generate > 0, "no data: give --data DIR ... or --generate N");
  if (a.generate > 0) MAGIST3R_REQUIRE(!a.out.empty(), "--generate needs --out (where the scenes are written)");
  training::ParseMagmaRegime(a.regime);  // before any scene is generated
  MagmaRunnerOptions ro;
  ro.weights = weights;
  ro.config = a.train.config;
  ro.random_weights = weights.empty();
  ro.seed = a.train.seed;
  ro.num_threads = a.train.num_threads;
  ro.device = a.train.device;
  auto runner = MagmaRunner::Create(ro);
  const MagmaConfig& config = runner->config();
  a.backbones.l2w_res = config.l2w_res;
  a.backbones.l2w_grid = config.l2w_grid;
  a.backbones.num_threads = a.train.num_threads;
  for (int i = 0; i < a.generate; ++i)
    a.data.push_back(GenerateScene(a.out + "/scenes/scene_" + std::to_string(a.scene_seed + i), a.scene_seed + i,
                                   a.scene_frames, a.scene_size, a.quiet));
  auto backbones = MagmaBackbones::Create(a.backbones);
  Pool pool;
  AddSamples(a.data, a, *backbones, a.samples_per_agent, a.train.seed + 1, "evaluation merges", &pool);
  MAGIST3R_REQUIRE(!pool.samples.empty(), "no merge could be drawn from the data");
  std::vector<double> rot, centre, total, reg, pose, geo, baseline;
  for (std::size_t i = 0; i < pool.samples.size(); ++i) {
    const MagmaTrainSample& s = pool.samples[i];
    const MagmaInput in = s.ToMagmaInput();
    const MagmaResult r = runner->Run(in);
    const training::NewViewErrors e = training::MagmaNewViewErrors(s, r.pts3d);
    rot.insert(rot.end(), e.rotation_deg.begin(), e.rotation_deg.end());
    for (int j = 0; j < s.num_new; ++j) {
      const float* m = &s.gt_c2w[(s.num_refs + j) * 16];
      const double tr = m[0] + m[5] + m[10];
      baseline.push_back(std::acos(std::clamp((tr - 1.0) / 2.0, -1.0, 1.0)) * 180.0 / M_PI);
    }
    centre.insert(centre.end(), e.centre_rel.begin(), e.centre_rel.end());
    const MagmaLossValues l =
        MagmaLossesOf(s, r.pts3d, r.conf, r.pose_enc, s.num_refs, static_cast<int>(i % s.num_refs), a.train);
    total.push_back(l.total);
    reg.push_back(l.reg);
    pose.push_back(l.pose);
    geo.push_back(l.geo);
  }
  auto share_below = [](const std::vector<double>& v, double x) {
    return v.empty() ? 0.0 : 100.0 * std::count_if(v.begin(), v.end(), [x](double e) { return e < x; }) / v.size();
  };
  auto mean = [](const std::vector<double>& v) {
    double t = 0;
    for (double x : v) t += x;
    return v.empty() ? std::nan("") : t / v.size();
  };
  std::printf("magma-eval: %s, %zu merges (%zu new views) from %zu datasets\n",
              weights.empty() ? "random weights" : weights.c_str(), pool.samples.size(), rot.size(), a.data.size());
  std::printf("  new-view rotation error: median %.2f deg, mean %.2f deg, %.1f %% under 5 deg, %.1f %% under 15 deg\n",
              MedianOf(rot), mean(rot), share_below(rot, 5), share_below(rot, 15));
  std::printf("  (the new views' rotation relative to the primary reference, the error of not registering them: "
              "median %.2f deg, mean %.2f deg)\n", MedianOf(baseline), mean(baseline));
  std::printf("  new-view centre error / mean scene distance: median %.3f, mean %.3f\n", MedianOf(centre), mean(centre));
  std::printf("  losses (paper's, mean): total %.4f, reg %.4f, pose %.4f, geo %.4f\n", mean(total), mean(reg),
              mean(pose), mean(geo));
  if (!out_json.empty()) {
    std::ofstream f(out_json);
    MAGIST3R_REQUIRE(f.good(), "cannot write ", out_json);
    f << nlohmann::json{{"weights", weights},
                        {"merges", pool.samples.size()},
                        {"new_views", rot.size()},
                        {"rotation_deg_median", MedianOf(rot)},
                        {"rotation_deg_mean", mean(rot)},
                        {"rotation_under_5deg_pct", share_below(rot, 5)},
                        {"rotation_under_15deg_pct", share_below(rot, 15)},
                        {"relative_rotation_deg_median", MedianOf(baseline)},
                        {"centre_rel_median", MedianOf(centre)},
                        {"centre_rel_mean", mean(centre)},
                        {"loss_total", mean(total)},
                        {"loss_reg", mean(reg)},
                        {"loss_pose", mean(pose)},
                        {"loss_geo", mean(geo)},
                        {"data", a.data}}
                .dump(1)
      << "\n";
  }
}

}  // namespace

void AddTrainMagmaCommand(CLI::App& app) {
  {
    auto a = std::make_shared<TrainArgs>();
    auto weights = std::make_shared<std::string>();
    auto json = std::make_shared<std::string>();
    a->samples_per_agent = 10;
    auto* cmd = app.add_subcommand("magma-eval", "MAGMA weights on merges of held-out data: how well the new views "
                                                 "are placed (rotation, centre) and the paper's losses");
    cmd->add_option("--weights", *weights, "MAGMA weights (empty: random weights from --seed)");
    cmd->add_option("--config", a->train.config, "MAGMA configuration JSON");
    cmd->add_option("--vggt-omega-weights", a->backbones.vggt_omega_weights, "Frozen VGGT-Omega (tokens)")->required();
    cmd->add_option("--vggt-omega-config", a->backbones.vggt_omega_config, "Its configuration JSON");
    cmd->add_option("--salad-weights", a->backbones.salad_weights, "Frozen SALAD (tokens)")->required();
    cmd->add_option("--salad-config", a->backbones.salad_config, "Its configuration JSON");
    cmd->add_option("--backbone-resolution", a->resolution, "Backbones' input side")->capture_default_str();
    cmd->add_option("--data", a->data, "Datasets with depth and ground-truth poses");
    cmd->add_option("--generate", a->generate, "Generate this many scenes (seeds --scene-seed, +1, ...) under --out");
    cmd->add_option("--out", a->out, "Folder for generated scenes");
    cmd->add_option("--scene-seed", a->scene_seed, "First scene seed")->capture_default_str();
    cmd->add_option("--scene-frames", a->scene_frames, "Frames per agent of generated scenes")->capture_default_str();
    cmd->add_option("--scene-size", a->scene_size, "Side of generated images")->capture_default_str();
    cmd->add_option("--regime", a->regime, "multi-agent or single-agent")->capture_default_str();
    cmd->add_option("--refs", a->refs, "References per merge")->capture_default_str();
    cmd->add_option("--views", a->views, "New views per merge")->capture_default_str();
    cmd->add_option("--samples-per-agent", a->samples_per_agent, "Merges per agent")->capture_default_str();
    cmd->add_option("--sim-preset", a->sim_preset, "Simulated source preset")->capture_default_str();
    cmd->add_option("--seed", a->train.seed, "Seed of the draws (and of random weights)")->capture_default_str();
    cmd->add_option("--threads", a->train.num_threads, "Torch threads")->capture_default_str();
    cmd->add_option("--json", *json, "Write the figures to this JSON file");
    cmd->add_flag("--quiet", a->quiet, "No progress bars");
    cmd->callback([a, weights, json] { RunMagmaEval(*a, *weights, *json); });
  }
  auto a = std::make_shared<TrainArgs>();
  auto* cmd = app.add_subcommand("train-magma", "Train MAGMA on merges from datasets with depth and poses, or on "
                                                "generated scenes (losses, schedule: nn/magma/magma_trainer.h)");
  cmd->add_option("--out", a->out, "Output folder (checkpoint, weights, train.json, report.html)")->required();
  cmd->add_option("--config", a->train.config, "MAGMA configuration JSON (data/magma/magma_tiny.json for "
                                               "magma-tiny; default: the released model)");
  cmd->add_option("--init-weights", a->train.init_weights, "Start from these MAGMA weights (fine-tuning)");
  cmd->add_option("--vggt-omega-weights", a->backbones.vggt_omega_weights, "Frozen VGGT-Omega (token provider)")
      ->required();
  cmd->add_option("--vggt-omega-config", a->backbones.vggt_omega_config, "Its configuration JSON");
  cmd->add_option("--salad-weights", a->backbones.salad_weights, "Frozen SALAD (token provider)")->required();
  cmd->add_option("--salad-config", a->backbones.salad_config, "Its configuration JSON");
  cmd->add_option("--backbone-resolution", a->resolution, "Backbones' input side (centre square)")
      ->capture_default_str();
  cmd->add_option("--data", a->data, "Training datasets (any layout with depth and ground-truth poses)");
  cmd->add_option("--val-data", a->val_data, "Validation datasets");
  cmd->add_option("--generate", a->generate, "Generate this many training scenes (seeds --scene-seed, +1, ...)")
      ->capture_default_str();
  cmd->add_option("--val-generate", a->val_generate, "Generate this many validation scenes (--val-scene-seed ...)")
      ->capture_default_str();
  cmd->add_option("--scene-seed", a->scene_seed, "First training scene seed")->capture_default_str();
  cmd->add_option("--val-scene-seed", a->val_scene_seed, "First validation scene seed")->capture_default_str();
  cmd->add_option("--scene-frames", a->scene_frames, "Frames per agent of generated scenes")->capture_default_str();
  cmd->add_option("--scene-size", a->scene_size, "Side of generated images")->capture_default_str();
  cmd->add_option("--regime", a->regime, "multi-agent (the paper's two trajectories) or single-agent")
      ->capture_default_str();
  cmd->add_option("--refs", a->refs, "References per merge (the paper's N)")->capture_default_str();
  cmd->add_option("--views", a->views, "New views per merge (the paper's m)")->capture_default_str();
  cmd->add_option("--samples-per-agent", a->samples_per_agent, "Training merges drawn per agent")
      ->capture_default_str();
  cmd->add_option("--val-samples-per-agent", a->val_samples_per_agent, "Validation merges per agent")
      ->capture_default_str();
  cmd->add_option("--min-covisibility", a->min_covisibility, "Least co-visibility of a merge's best reference")
      ->capture_default_str();
  cmd->add_option("--sim-preset", a->sim_preset, "Simulated source preset for the point maps")->capture_default_str();
  cmd->add_option("--steps", a->train.total_steps, "Optimiser steps (the cosine schedule's length)")
      ->capture_default_str();
  cmd->add_option("--batch", a->batch, "Merges per step")->capture_default_str();
  cmd->add_option("--lr", a->train.lr, "Peak learning rate")->capture_default_str();
  cmd->add_option("--warmup", a->train.warmup_steps, "Linear warm-up steps")->capture_default_str();
  cmd->add_option("--min-lr-ratio", a->train.min_lr_ratio, "Final learning rate / peak")->capture_default_str();
  cmd->add_option("--weight-decay", a->train.weight_decay, "AdamW weight decay")->capture_default_str();
  cmd->add_option("--clip-grad", a->train.clip_grad_norm, "Gradient-norm clipping")->capture_default_str();
  cmd->add_option("--beta", a->train.beta, "Confidence regularisation of L_reg")->capture_default_str();
  cmd->add_option("--w-reg", a->train.w_reg, "Weight of L_reg")->capture_default_str();
  cmd->add_option("--w-pose", a->train.w_pose, "Weight of L_pose")->capture_default_str();
  cmd->add_option("--w-geo", a->train.w_geo, "Weight of L_geo (0: the ablation without it)")->capture_default_str();
  cmd->add_option("--val-every", a->val_every, "Validation every N steps")->capture_default_str();
  cmd->add_option("--checkpoint-every", a->checkpoint_every, "Checkpoint every N steps")->capture_default_str();
  cmd->add_flag("--resume", a->resume, "Continue the run in --out from its checkpoint (same data order and step)");
  cmd->add_option("--seed", a->train.seed, "Seed of the initialisation, data order and draws")
      ->capture_default_str();
  cmd->add_option("--device", a->train.device, "Torch device")->capture_default_str();
  cmd->add_option("--threads", a->train.num_threads, "Torch intra-op threads (0 = default)")->capture_default_str();
  cmd->add_option("--mixed-precision", a->train.mixed_precision,
                  "off (float32) or bf16 (MAGMA's forward under bfloat16 autocast; losses and AdamW in float32)")
      ->capture_default_str();
  cmd->add_option("--train-vggt-omega-blocks", a->train.train_vggt_omega_blocks,
                  "Train the last K blocks of VGGT-Omega's aggregator with MAGMA (0: frozen); writes "
                  "OUT/vggt_omega.safetensors")
      ->capture_default_str();
  cmd->add_option("--train-salad-blocks", a->train.train_salad_blocks,
                  "Train the last K blocks of SALAD's DINOv2 and its final norm with MAGMA (0: frozen); writes "
                  "OUT/salad.safetensors")
      ->capture_default_str();
  cmd->add_option("--world-size", a->train.data_parallel.world_size,
                  "Data-parallel training (c10d Gloo): processes in all, each started with the same options and "
                  "its own --rank and --out")
      ->capture_default_str();
  cmd->add_option("--rank", a->train.data_parallel.rank, "Data-parallel: this process's rank in [0, --world-size)")
      ->capture_default_str();
  cmd->add_option("--master", a->train.data_parallel.master,
                  "Data-parallel: HOST:PORT of rank 0 (its rendezvous store)")
      ->capture_default_str();
  cmd->add_option("--dist-timeout", a->train.data_parallel.timeout_seconds,
                  "Data-parallel: seconds to wait for the other ranks")
      ->capture_default_str();
  cmd->add_flag("--quiet", a->quiet, "No progress bars");
  cmd->callback([a] { RunTrain(*a); });
}
#else
void AddTrainMagmaCommand(CLI::App& app) {
  for (const char* name : {"train-magma", "magma-eval"}) {
    auto* cmd = app.add_subcommand(name, "MAGMA training (not available: built without LibTorch)");
    cmd->allow_extras();
    cmd->callback([name] {
      ThrowError("magist3r ", name, ": this binary was built without LibTorch (MAGIST3R_WITH_TORCH=OFF)");
    });
  }
}
#endif

}  // namespace magist3r::cli
