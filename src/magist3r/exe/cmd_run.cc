// `magist3r run`: reconstruct the agents of a dataset.
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "magist3r/eval/evaluate_run.h"
#include "magist3r/eval/report.h"
#include "magist3r/exe/commands.h"
#include "magist3r/exe/live_view.h"
#include "magist3r/exe/official_run.h"
#include "magist3r/exe/run_support.h"
#include "magist3r/io/dataset.h"
#include "magist3r/map/reconstruction.h"
#include "magist3r/util/check.h"
#include "magist3r/util/strings.h"
#include "magist3r/viewer/glb_writer.h"
#include "magist3r/viewer/viewer_scene.h"
#include "magist3r/exe/magma_files.h"
#ifdef MAGIST3R_HAVE_VGGT
#include "magist3r/exe/magma_loop_predictor.h"
#endif

namespace magist3r::cli {
namespace {

struct RunArgs {
  std::string dataset;
  std::string format = "auto";
  std::string agents = "all";
  std::string out;
  RunOptions options;
  bool quiet = false;
  bool no_pgo = false;
  bool cloud_verification = false;
  bool no_fusion = false;
  bool no_eval = false;
  bool overwrite = false;
  bool skip_bad_agents = false;
  std::string sim_preset = "vggt-like";
  std::vector<std::string> sim_sets;
  std::string merge = "points";  // parsed into options.server.merge
  std::string replay_order;      // a run.json (or run folder) whose server.order is replayed
  // --preset official / --align magma: the official MAGiSt3R pipeline (exe/official_run.h).
  std::string preset;
  std::string magma_weights, magma_config;
  bool magma_random_weights = false;
  bool synthetic_tokens = false;
  std::string vggt_omega_weights, vggt_omega_config, salad_weights, salad_config;
  int backbone_resolution = 416;
  std::string frame_selection = "covisibility";  // --align magma: covisibility (recon.py) or stride
  std::string export_format;                     // --export glb
  std::string http, http_port_file;              // the live view
  CLI::Option* stride_option = nullptr;
  CLI::Option* tau_loop_option = nullptr;
  bool Official() const {
    return preset == "official" || preset == "paper" || options.pipeline.aligner_name == "magma";
  }
};

// Options checked at the edge, with their ranges, before anything is opened.
MagmaFiles MagmaFilesOf(const RunArgs& a) {
  MagmaFiles f;
  f.magma_weights = a.magma_weights;
  f.magma_config = a.magma_config;
  f.magma_random_weights = a.magma_random_weights;
  f.vggt_omega_weights = a.vggt_omega_weights;
  f.vggt_omega_config = a.vggt_omega_config;
  f.salad_weights = a.salad_weights;
  f.salad_config = a.salad_config;
  f.backbone_resolution = a.backbone_resolution;
  return f;
}

void CheckRunArgs(const RunArgs& a) {
  const RunOptions& o = a.options;
  const int width = o.source.simulated.width;
  MAGIST3R_REQUIRE(width == 0 || (width >= 16 && width <= 4096),
                   "--width must be 0 (native) or in [16, 4096], got ", width);
  MAGIST3R_REQUIRE(o.threads >= 0 && o.threads <= 1024, "--threads must be in [0, 1024], got ", o.threads);
  MAGIST3R_REQUIRE(o.pipeline.window.frame_stride >= 1 && o.pipeline.window.frame_stride <= 1000000,
                   "--stride must be in [1, 1000000], got ", o.pipeline.window.frame_stride);
  MAGIST3R_REQUIRE(o.pipeline.window.window_size >= 2 && o.pipeline.window.window_size <= 1024,
                   "--window must be in [2, 1024], got ", o.pipeline.window.window_size);
  MAGIST3R_REQUIRE(o.pipeline.submap.max_points >= 100 && o.pipeline.submap.max_points <= 100000000,
                   "--submap-points must be in [100, 100000000], got ", o.pipeline.submap.max_points);
  MAGIST3R_REQUIRE(o.server.merger.joint_frames_per_side >= 1 && o.server.merger.joint_frames_per_side <= 64,
                   "--joint-frames must be in [1, 64], got ", o.server.merger.joint_frames_per_side);
  MAGIST3R_REQUIRE(std::isfinite(o.server.merger.joint_max_rotation_deg) && o.server.merger.joint_max_rotation_deg > 0 &&
                       o.server.merger.joint_max_rotation_deg <= 180,
                   "--joint-max-rotation must be in (0, 180] degrees, got ", o.server.merger.joint_max_rotation_deg);
  MAGIST3R_REQUIRE(std::isfinite(o.server.merger.joint_fallback_max_rotation_deg) &&
                       o.server.merger.joint_fallback_max_rotation_deg >= 0 &&
                       o.server.merger.joint_fallback_max_rotation_deg <= 180,
                   "--joint-fallback-max-rotation must be in [0, 180] degrees, got ",
                   o.server.merger.joint_fallback_max_rotation_deg);
  MAGIST3R_REQUIRE(o.pipeline.submap.min_voxel_frames >= 1 && o.pipeline.submap.min_voxel_frames <= 1000,
                   "--min-voxel-frames must be in [1, 1000], got ", o.pipeline.submap.min_voxel_frames);
  MAGIST3R_REQUIRE(std::isfinite(o.pipeline.submap.min_confidence) && o.pipeline.submap.min_confidence >= 0 &&
                       o.pipeline.submap.min_confidence <= 1e6,
                   "--min-conf must be in [0, 1e6], got ", o.pipeline.submap.min_confidence);
  const SchedulerOptions& sc = o.server.scheduler;
  MAGIST3R_REQUIRE(std::isfinite(sc.max_wait_seconds) && sc.max_wait_seconds <= 1e6,
                   "--server-max-wait must be a number of seconds <= 1e6 (negative: wait as long as it takes), got ",
                   sc.max_wait_seconds);
  MAGIST3R_REQUIRE(sc.inbox_capacity >= 0 && sc.inbox_capacity <= 1000000,
                   "--inbox-capacity must be in [0, 1000000] (0: unbounded), got ", sc.inbox_capacity);
  MAGIST3R_REQUIRE(a.preset.empty() || a.preset == "official" || a.preset == "paper",
                   "--preset must be official (the MAGiSt3R release's pipeline: --align magma with recon.py's "
                   "settings) or paper (the same with the paper's m = 10, s = 5, tau_loop = 0.6), got '", a.preset,
                   "'");
  if (a.Official()) {
    MAGIST3R_REQUIRE(a.frame_selection == "covisibility" || a.frame_selection == "stride",
                     "--frame-selection must be covisibility or stride, got '", a.frame_selection, "'");
    // The other intra-agent aligners' options do not apply; the source's do.
    if (o.source.name != "vggt-omega") {
      // With both backbones given, another source's point maps get their tokens (magma-tiny on generated scenes).
      MAGIST3R_REQUIRE(a.vggt_omega_weights.empty() == a.salad_weights.empty(),
                       "--align magma with --source ", o.source.name, ": MAGMA's tokens from the backbones need both "
                       "--vggt-omega-weights and --salad-weights (or neither, with a source that computes tokens or "
                       "--synthetic-tokens)");
      MAGIST3R_REQUIRE(a.vggt_omega_weights.empty() || !a.synthetic_tokens,
                       "--synthetic-tokens and the backbones' --vggt-omega-weights / --salad-weights exclude each other");
      o.source.Check();
    }
    return;
  }
  const bool magma_merge = o.fusion && o.server.merge == MergeStrategy::kMagma;
  if (magma_merge) {
    // The inter-agent MAGMA merge: MAGMA and the backbones that give it tokens.
    MagmaFilesOf(a).Check();
    MAGIST3R_REQUIRE(!a.synthetic_tokens, "--synthetic-tokens does not go with --merge magma (the backbones give "
                     "the tokens)");
  } else {
    MAGIST3R_REQUIRE(o.source.name == "vggt-omega" || (a.vggt_omega_weights.empty() && a.vggt_omega_config.empty()),
                     "--vggt-omega-weights and --vggt-omega-config are for --source vggt-omega (or --merge magma)");
    MAGIST3R_REQUIRE(o.server.loop.descriptor.name == "salad" || (a.salad_weights.empty() && a.salad_config.empty()),
                     "--salad-weights and --salad-config need --descriptor salad (or --source vggt-omega, or "
                     "--merge magma)");
    MAGIST3R_REQUIRE(a.magma_weights.empty() && a.magma_config.empty() && !a.magma_random_weights &&
                         !a.synthetic_tokens,
                     "--magma-weights, --magma-config, --magma-random-weights and --synthetic-tokens need --align "
                     "magma (or --preset official, or --merge magma)");
  }
  o.Check();  // the remaining ranges (--overlap, --tau-loop, --orb-features, ...)
}

// Everything after the output folder is checked: open, reconstruct, write,
// evaluate.
void RunAfterChecks(RunArgs* args, const std::vector<std::string>& previous_run) {
  RunOptions& opt = args->options;
  DatasetOptions dopt;
  dopt.format = args->format;
  dopt.skip_bad_agents = args->skip_bad_agents;
  const auto dataset = OpenDataset(args->dataset, dopt);
  for (const std::string& skipped : dataset->skipped_agents)
    std::fprintf(stderr, "magist3r run: warning: %s; skipped (--skip-bad-agents)\n", skipped.c_str());
  std::vector<std::string> agents;
  for (const std::string& a : Split(args->agents, ','))
    if (!Trim(a).empty()) agents.push_back(Trim(a));
  if (args->Official()) {
    OfficialRunArgs oa;
    oa.dataset = dataset.get();
    oa.agents = agents;
    oa.out = args->out;
    oa.source = opt.source;
    oa.stride = opt.pipeline.window.frame_stride;
    oa.progress = !args->quiet;
    oa.magma_weights = args->magma_weights;
    oa.magma_config = args->magma_config;
    oa.device = opt.source.vggt.device;
    oa.magma_random_weights = args->magma_random_weights;
    oa.synthetic_tokens = args->synthetic_tokens;
    oa.vggt_omega_weights = args->vggt_omega_weights;
    oa.vggt_omega_config = args->vggt_omega_config;
    oa.salad_weights = args->salad_weights;
    oa.salad_config = args->salad_config;
    oa.resolution = args->backbone_resolution;
    oa.covisibility_selection = args->frame_selection == "covisibility";
    oa.paper = args->preset == "paper";
    // recon.py selects among every frame: --stride applies only when given.
    if (args->stride_option && args->stride_option->count() == 0) oa.stride = 1;
    oa.options_json = {{"dataset", args->dataset}, {"format", dataset->format}, {"agents", args->agents},
                       {"preset", args->preset},   {"align", "magma"},          {"source", opt.source.name},
                       {"stride", oa.stride},      {"magma_weights", args->magma_weights},
                       {"magma_config", args->magma_config}, {"magma_random_weights", args->magma_random_weights},
                       {"synthetic_tokens", args->synthetic_tokens}, {"sim_preset", args->sim_preset},
                       {"vggt_omega_weights", args->vggt_omega_weights}, {"salad_weights", args->salad_weights},
                       {"backbone_resolution", args->backbone_resolution},
                       {"frame_selection", args->frame_selection}};
    RemoveRunFiles(args->out, previous_run);
    const std::vector<std::string> written = RunOfficialAgents(oa);
    std::printf("magist3r run: %zu agent%s, official pipeline (MAGMA%s), source %s; outputs in %s\n", written.size(),
                written.size() == 1 ? "" : "s", args->magma_random_weights ? " at random weights" : "",
                opt.source.name.c_str(), args->out.c_str());
    bool has_gt = false;
    for (const auto& a : dataset->agents) has_gt = has_gt || a->HasGroundTruth();
    if (has_gt && !args->no_eval) EvaluateRunFolder(*dataset, args->out, written);
    return;
  }
#ifdef MAGIST3R_HAVE_VGGT
  if (opt.fusion && opt.server.merge == MergeStrategy::kMagma) {
    std::map<std::string, const AgentSequence*> by_name;
    for (const auto& a : dataset->agents) by_name[a->name()] = a.get();
    MagmaFiles f = MagmaFilesOf(*args);
    f.device = opt.source.vggt.device;
    opt.magma = MakeMagmaLoopPredictor(f, CreatePointMapSource(opt.source), [by_name](const std::string& agent) {
      const auto it = by_name.find(agent);
      return it == by_name.end() ? nullptr : it->second;
    });
  }
#else
  MAGIST3R_REQUIRE(!opt.fusion || opt.server.merge != MergeStrategy::kMagma,
                   "--merge magma: this binary was built without LibTorch (MAGIST3R_WITH_TORCH=OFF)");
#endif
  // --http: the live view while the agents run.
  LiveMap live;
  std::unique_ptr<LiveViewServer> live_server;
  if (!args->http.empty()) {
    MAGIST3R_REQUIRE(opt.fusion, "--http: the live view shows the map server's map; not with --no-fusion or --final-ricp");
    opt.on_submap = [&live](const SubmapMessage& m) { live.Add(m); };
    opt.on_server = [&](const MapServer& server) {
      live_server = StartLiveView(live, server, args->http, args->http_port_file, "run");
    };
  }
  const RunResult result = ReconstructAgents(*dataset, agents, opt);
  live_server.reset();
  const nlohmann::json options_json = {
      {"dataset", args->dataset},
      {"format", dataset->format},
      {"agents", args->agents},
      {"source", opt.source.name},
      {"align", opt.pipeline.aligner_name},
      {"stride", opt.pipeline.window.frame_stride},
      {"window", opt.pipeline.window.window_size},
      {"overlap", opt.pipeline.window.overlap},
      {"conf_percentile", opt.pipeline.submap.confidence_percentile},
      {"min_conf", opt.pipeline.submap.min_confidence},
      {"submap_points", opt.pipeline.submap.max_points},
      {"min_voxel_frames", opt.pipeline.submap.min_voxel_frames},
      {"merge_max_rms", opt.pipeline.aligner.max_relative_rms},
      {"merge_min_inliers", opt.pipeline.aligner.min_inlier_ratio},
      {"merge_rms_keep", opt.pipeline.aligner.rms_keep},
      {"width", opt.source.simulated.width},
      {"seed", opt.source.simulated.seed},
      {"sim_preset", args->sim_preset},
      {"sim", args->sim_sets},
      {"fusion", opt.fusion},
      {"pgo", opt.server.optimize},
      {"optimize_loop_interval", opt.server.loop_optimize_interval},
      {"merge", MergeStrategyName(opt.server.merge)},
      {"joint_frames", opt.server.merger.joint_frames_per_side},
      {"joint_max_rotation", opt.server.merger.joint_max_rotation_deg},
      {"joint_fallback_points", opt.server.merger.joint_fallback_points},
      {"joint_fallback_max_rotation", opt.server.merger.joint_fallback_max_rotation_deg},
      {"server_max_wait", opt.server.scheduler.max_wait_seconds},
      {"inbox_capacity", opt.server.scheduler.inbox_capacity},
      {"replay_order", args->replay_order},
      {"calibrate_information", opt.server.calibrate_information},
      {"final_ricp", opt.final_ricp_baseline},
      {"tau_loop", opt.server.loop.database.tau_loop},
      {"loop_inliers", opt.server.loop.verification.min_inliers},
      {"loop_guided_min_inliers", opt.server.loop.verification.guided_min_inliers},
      {"orb_features", opt.server.loop.orb.max_features},
      {"loop_views", opt.server.loop.orb.views},
      {"link_min_views", opt.server.linker.link_min_views},
      {"pcm_agent_wide", opt.server.linker.pcm_agent_wide},
      {"pcm_drift", opt.server.linker.pcm_drift},
      {"refused_link_retry", opt.server.linker.refused_retry_submaps},
      {"link_consensus", opt.server.linker.clique_consensus},
      {"loop_proposals", opt.server.loop_proposals},
      {"proposal_radius", opt.server.proposal_radius_relative},
      {"proposal_max_angle", opt.server.proposal_max_angle_deg},
      {"proposal_prior_radius", opt.server.proposal_prior_radius},
      {"descriptor", opt.server.loop.descriptor.name},
      {"salad_weights", args->salad_weights},
      {"skipped_agents", dataset->skipped_agents}};
  RemoveRunFiles(args->out, previous_run);
  WriteRunOutputs(args->out, result, opt, options_json);
  if (args->export_format == "glb") {
    const std::string glb = (std::filesystem::path(args->out) / "global.glb").string();
    WriteGlb(glb, LoadViewerScene(args->out, 0));
    std::printf("magist3r run: %s (points, trajectories and cameras for glTF viewers)\n", glb.c_str());
  }
  const std::string merge = opt.fusion ? MergeStrategyName(opt.server.merge)
                            : opt.final_ricp_baseline ? "final RICP baseline" : "none (--no-fusion)";
  std::printf("magist3r run: %zu agent%s, source %s, align %s, merge %s%s\n%s  outputs in %s\n",
              result.agents.size(), result.agents.size() == 1 ? "" : "s", opt.source.name.c_str(),
              opt.pipeline.aligner_name.c_str(), merge.c_str(),
              opt.fusion && !opt.server.optimize ? " (no pose graph)" : "",
              RunSummary(result).c_str(), args->out.c_str());
  bool has_gt = false;
  for (const auto& a : dataset->agents) has_gt = has_gt || a->HasGroundTruth();
  if (has_gt && !args->no_eval) {
    std::vector<std::string> run_agents;
    for (const AgentResult& a : result.agents) run_agents.push_back(a.agent);
    EvaluateRunFolder(*dataset, args->out, run_agents);
  }
}

void RunCommand(RunArgs* args) {
  RunOptions& opt = args->options;
  opt.pipeline.progress = !args->quiet;
  opt.server.optimize = !args->no_pgo;
  opt.server.cloud_verification = args->cloud_verification;
  opt.server.merge = ParseMergeStrategy(args->merge);
  opt.fusion = !args->no_fusion && !opt.final_ricp_baseline;
  opt.source.rgbd.max_width = std::max(opt.source.rgbd.max_width, 0);
  // The simulated source: the preset first, then --width, --seed and every --sim on top.
  opt.source.simulated =
      SimulatedOptionsFromFlags(args->sim_preset, opt.source.simulated.width, opt.source.simulated.seed, args->sim_sets);
  // --source vggt-omega: the network's weights from --vggt-omega-weights (or --weights).
  if (args->vggt_omega_weights.empty() && opt.source.name == "vggt-omega") args->vggt_omega_weights = opt.source.vggt.weights;
  opt.source.vggt_omega.runner.weights = args->vggt_omega_weights;
  opt.source.vggt_omega.runner.config = args->vggt_omega_config;
  opt.source.vggt_omega.runner.device = opt.source.vggt.device;
  // --descriptor salad reads the SALAD options of the command line.
  opt.server.loop.descriptor.salad.weights = args->salad_weights;
  opt.server.loop.descriptor.salad.config = args->salad_config;
  opt.server.loop.descriptor.salad.device = opt.source.vggt.device;
  // SALAD's cosine scores: the authors' threshold 0.70 unless --tau-loop says otherwise (the paper's 0.6).
  if (opt.server.loop.descriptor.name == "salad" && args->tau_loop_option && args->tau_loop_option->count() == 0)
    opt.server.loop.database.tau_loop = 0.70;
  MAGIST3R_REQUIRE(args->export_format.empty() || args->export_format == "glb",
                   "--export must be glb (points, trajectories and cameras as binary glTF), got '", args->export_format,
                   "'");
  CheckRunArgs(*args);
  // Read before the output folder is prepared: it may be the same folder.
  if (!args->replay_order.empty()) opt.server.scheduler.replay = ReadServeOrder(args->replay_order);
  {
    std::error_code ec;
    MAGIST3R_REQUIRE(std::filesystem::exists(args->dataset, ec), "--dataset ", args->dataset, ": not found");
  }
  // The output folder before the work starts (a run may take hours).
  bool created_out = false;
  const std::vector<std::string> previous_run =
      PrepareRunOutputFolder(args->out, args->dataset, args->overwrite, &created_out);
  try {
    RunAfterChecks(args, previous_run);
  } catch (...) {
    // A run that fails leaves no empty output folder of its own behind.
    std::error_code ec;
    if (created_out && std::filesystem::is_empty(args->out, ec)) std::filesystem::remove(args->out, ec);
    throw;
  }
}

}  // namespace

void AddRunCommand(CLI::App& app) {
  auto args = std::make_shared<RunArgs>();
  auto* cmd = app.add_subcommand("run", "Reconstruct the agents of a dataset (trajectories, map, run.json)");
  RunOptions& o = args->options;
  cmd->add_option("--dataset", args->dataset, "Dataset folder (or video file)")->required();
  cmd->add_option("--format", args->format, "Dataset layout: auto, replica, aria, tum, scannet, scannetpp, ase, images, video")
      ->capture_default_str();
  cmd->add_option("--agents", args->agents, "Comma-separated agent names, or 'all'")->capture_default_str();
  cmd->add_option("--out", args->out, "Output folder")->required();
  cmd->add_option("--source", o.source.name,
                  "Point-map source: " + PointMapSourceNames() + " (with --preset official, vggt-omega is the "
                  "release's VGGT-Omega and SALAD at 416 px)")
      ->capture_default_str();
  cmd->add_option("--preset", args->preset,
                  "official: the MAGiSt3R release's pipeline (recon.py: windows of 10 every 7, keyframes 0 and 4, "
                  "references by SALAD, MAGMA, RANSAC Sim(3) and its gates, anchor and per-frame fallbacks, the "
                  "window pose graph), each agent on its own; the same as --align magma. paper: the same with the "
                  "paper's numbers (windows of m = 10 every s = 5, retrieval threshold tau_loop = 0.6)");
  cmd->add_option("--magma-weights", args->magma_weights,
                  "--align magma: MAGMA weights (safetensors; convert magist3r.pth with "
                  "scripts/convert_magma_checkpoint.py)");
  cmd->add_option("--magma-config", args->magma_config, "--align magma: MAGMA configuration JSON (default: released)");
  cmd->add_flag("--magma-random-weights", args->magma_random_weights,
                "--align magma: random MAGMA weights (tests the pipeline's logic: MAGMA then registers nothing and "
                "the fallbacks place the windows)");
  cmd->add_flag("--synthetic-tokens", args->synthetic_tokens,
                "--align magma with a source that computes no VGGT-Omega/SALAD tokens: random tokens and "
                "descriptors (the pipeline's logic only)");
  cmd->add_option("--vggt-omega-weights", args->vggt_omega_weights,
                  "--source vggt-omega: VGGT-Omega weights (safetensors from vggt_omega_1b_416_reproduce.pt; "
                  "--weights works too); --align magma with another source and --salad-weights: the backbones "
                  "that give MAGMA its tokens over that source's point maps (magma-tiny: data/*/parity/dev.*)");
  cmd->add_option("--vggt-omega-config", args->vggt_omega_config, "--source vggt-omega: VGGT-Omega configuration JSON");
  cmd->add_option("--descriptor", o.server.loop.descriptor.name,
                  "Global descriptor of the loop detection: bow-orb (ORB words) or salad (needs --salad-weights)")
      ->capture_default_str();
  cmd->add_option("--salad-weights", args->salad_weights,
                  "--source vggt-omega or --descriptor salad: SALAD weights (safetensors from dino_salad_2048_64.ckpt)");
  cmd->add_option("--salad-config", args->salad_config, "--source vggt-omega: SALAD backbone configuration JSON");
  cmd->add_option("--frame-selection", args->frame_selection,
                  "--align magma: covisibility (recon.py: the farthest frame still 90 % co-visible, 8 to 40 ahead, "
                  "among every --stride-th frame; --stride defaults to 1 here) or stride (every --stride-th frame)")
      ->capture_default_str();
  cmd->add_option("--backbone-resolution", args->backbone_resolution,
                  "--source vggt-omega: side of the centre square the backbones see (recon.py: 416)")
      ->capture_default_str();
  cmd->add_option("--align", o.pipeline.aligner_name,
                  "Intra-agent merge: overlap, ricp, or magma (the official pipeline, see --preset)")
      ->capture_default_str();
  args->stride_option = cmd->add_option("--stride", o.pipeline.window.frame_stride, "Take every s-th video frame")
      ->capture_default_str();
  cmd->add_option("--window", o.pipeline.window.window_size, "Frames per window (m)")->capture_default_str();
  cmd->add_option("--overlap", o.pipeline.window.overlap, "Frames shared by consecutive windows (o)")
      ->capture_default_str();
  cmd->add_option("--conf-percentile", o.pipeline.submap.confidence_percentile,
                  "Drop this percentage of each window's least confident pixels")
      ->capture_default_str();
  cmd->add_option("--min-conf", o.pipeline.submap.min_confidence, "Absolute confidence threshold")
      ->capture_default_str();
  cmd->add_option("--min-voxel-frames", o.pipeline.submap.min_voxel_frames,
                  "Submap cloud: keep a voxel only when this many frames of the window put a point in it "
                  "(1: all; 2 drops per-frame depth outliers floating in free space)")
      ->capture_default_str();
  cmd->add_option("--submap-points", o.pipeline.submap.max_points, "Point budget per submap")
      ->capture_default_str();
  cmd->add_option("--width", o.source.simulated.width, "simulated source: prediction width (0 = native)")
      ->capture_default_str();
  cmd->add_option("--seed", o.source.simulated.seed, "simulated source: seed of its errors")
      ->capture_default_str();
  cmd->add_option("--sim-preset", args->sim_preset,
                  "simulated source: error model preset (mild, vggt-like, hard)")
      ->capture_default_str();
  cmd->add_option("--sim", args->sim_sets,
                  "simulated source: set one error-model field, KEY=VALUE (repeatable; e.g. "
                  "--sim depth_sigma=0.02 --sim drift_frames=300)");
  cmd->add_option("--weights", o.source.vggt.weights,
                  "vggt source: the network's weights (safetensors converted from model.pt)");
  cmd->add_option("--vggt-config", o.source.vggt.config,
                  "vggt source: configuration JSON (default: the released VGGT-1B)");
  cmd->add_option("--device", o.source.vggt.device, "vggt source: cpu, cuda or cuda:N")
      ->capture_default_str();
  cmd->add_option("--threads", o.threads, "Agents processed at once (0 = one per core)")
      ->capture_default_str();
  cmd->add_option("--merge", args->merge,
                  "Loop merge strategy: points (verified feature matches), ricp (FPFH + ICP), "
                  "joint (the source re-run on frames of both sides) or magma (MAGMA registers the candidate's "
                  "frames against the query's; needs --magma-weights, --vggt-omega-weights, --salad-weights)")
      ->capture_default_str();
  cmd->add_option("--magma-refs", o.server.merger.magma_refs, "--merge magma: frames of the query's submap (N)")
      ->capture_default_str();
  cmd->add_option("--magma-views", o.server.merger.magma_views, "--merge magma: frames of the candidate's submap")
      ->capture_default_str();
  cmd->add_option("--server-max-wait", o.server.scheduler.max_wait_seconds,
                  "Map server: longest wait (s) for the agent whose turn it is before serving another "
                  "(negative: lock-step, wait as long as it takes)")
      ->capture_default_str();
  cmd->add_option("--inbox-capacity", o.server.scheduler.inbox_capacity,
                  "Map server: submaps queued per agent before the agent waits (0: unbounded)")
      ->capture_default_str();
  cmd->add_option("--replay-order", args->replay_order,
                  "Map server: serve submaps in the order of an earlier run (its run.json or folder; "
                  "the order is server.order there)");
  cmd->add_option("--joint-frames", o.server.merger.joint_frames_per_side,
                  "--merge joint: frames per side in the joint window")
      ->capture_default_str();
  cmd->add_option("--joint-max-rotation", o.server.merger.joint_max_rotation_deg,
                  "--merge joint: a joint estimate more than this many degrees from the verified feature matches' "
                  "fails")
      ->capture_default_str();
  cmd->add_option("--joint-fallback-points", o.server.merger.joint_fallback_points,
                  "--merge joint: where the joint estimate fails, use the feature matches' own (the points merge) "
                  "instead of losing the loop")
      ->capture_default_str();
  cmd->add_option("--joint-fallback-max-rotation", o.server.merger.joint_fallback_max_rotation_deg,
                  "--merge joint: no fallback where the joint estimate is more than this many degrees from the "
                  "feature matches' (the loop fails)")
      ->capture_default_str();
  cmd->add_flag("--no-pgo", args->no_pgo, "Do not optimise the pose graph (loops still link agents)");
  cmd->add_flag("--cloud-verification", args->cloud_verification,
                "Loops: register an inter-agent candidate that failed feature verification again on the two "
                "submaps' clouds (FPFH RANSAC + ICP), verified by the same dense check (slower; off by default)");
  cmd->add_option("--loop-icp-refine", o.server.loop_icp_refine,
                  "Loops: refine each verified loop's feature estimate by ICP on the two submaps' clouds, kept "
                  "when it moves the estimate little and passes the dense check (true or false)")
      ->capture_default_str();
  cmd->add_option("--loop-proposals", o.server.loop_proposals,
                  "Loops: for each verified loop between two components that waits for a second one, verify up "
                  "to this many more keyframe pairs that its hypothesis puts at the same place (0: off)")
      ->capture_default_str();
  cmd->add_option("--proposal-radius", o.server.proposal_radius_relative,
                  "Loop proposals: camera centres within this share of the loop's reference depth")
      ->capture_default_str();
  cmd->add_option("--proposal-prior-radius", o.server.proposal_prior_radius,
                  "Loop proposals: verify from the matches within this share of the depth of where the hypothesis "
                  "puts them (0: the ratio-test verification of retrieved candidates)")
      ->capture_default_str();
  cmd->add_option("--proposal-max-angle", o.server.proposal_max_angle_deg,
                  "Loop proposals: viewing directions within this many degrees")
      ->capture_default_str();
  cmd->add_option("--cloud-voxel", o.server.cloud_aligner.ricp_voxel_relative,
                  "Cloud verification: FPFH voxel, relative to the query's median depth")
      ->capture_default_str();
  cmd->add_option("--cloud-refine-voxel", o.server.cloud_aligner.ricp_refine_voxel_relative,
                  "Cloud verification: ICP refined down to this voxel (relative; 0: no refinement)")
      ->capture_default_str();
  cmd->add_option("--cloud-max-per-query", o.server.cloud_max_per_query,
                  "Cloud verification: failed candidates of one query registered at most (best score first)")
      ->capture_default_str();
  cmd->add_option("--cloud-iterations", o.server.cloud_aligner.ricp_max_iterations,
                  "Cloud verification: RANSAC iterations at most")
      ->capture_default_str();
  cmd->add_option("--local-optimization-nodes", o.server.local_optimization_nodes,
                  "Map server: above this many nodes, optimise while the map grows only the nodes nearest to "
                  "what changed, at most this many (0: always the whole graph; the final solve is whole)")
      ->capture_default_str();
  cmd->add_option("--optimize-loop-interval", o.server.loop_optimize_interval,
                  "Map server: after a new loop, optimise only when this many submaps came since the last "
                  "optimisation (0: after every loop; bounds the back end's cost with many agents)")
      ->capture_default_str();
  cmd->add_flag("--no-fusion", args->no_fusion,
                "Reconstruct each agent alone (no map server, no loops)");
  cmd->add_flag("--final-ricp", o.final_ricp_baseline,
                "Baseline: each agent alone, then RICP between the final agent maps (implies --no-fusion)");
  cmd->add_option("--final-ricp-max-points", o.final_ricp_max_points,
                  "--final-ricp: at most this many points of the world map at RICP's feature voxel")
      ->capture_default_str();
  cmd->add_option("--merge-max-rms", o.pipeline.aligner.max_relative_rms,
                  "Intra-agent merge: largest RMS of the shared frames' residuals, relative to the depth")
      ->capture_default_str();
  cmd->add_option("--merge-min-inliers", o.pipeline.aligner.min_inlier_ratio,
                  "Intra-agent merge: smallest share of the shared frames' correspondences whose residual is under "
                  "the Huber threshold, in [0, 1]")
      ->capture_default_str();
  cmd->add_option("--merge-rms-keep", o.pipeline.aligner.rms_keep,
                  "Intra-agent merge: the RMS is over this share of the shared frames' residuals, the smallest "
                  "(1: all, outliers included)")
      ->capture_default_str();
  cmd->add_option("--min-link-loops", o.server.linker.min_link_loops,
                  "Mutually consistent loops needed to link two components")
      ->capture_default_str();
  cmd->add_option("--revalidate-links", o.server.revalidate_links_every,
                  "Linking: check a link again by the free-space check each time its two sides have this many more "
                  "submaps (while no third side joined); refused, it is undone (0: never)")
      ->capture_default_str();
  cmd->add_option("--revalidate-below-loops", o.server.revalidate_below_loops,
                  "Linking: --revalidate-links re-checks only links made on fewer consistent loops than this")
      ->capture_default_str();
  cmd->add_option("--single-loop-min-views", o.server.linker.single_loop_min_views,
                  "Link two components on a single loop when the free-space check compared at least this many "
                  "submaps on each side (0: never; a link needs --min-link-loops); with fewer it is proposed again as "
                  "the sides grow, and at the end of the run on the views there are")
      ->capture_default_str();
  cmd->add_option("--link-min-views", o.server.linker.link_min_views,
                  "Link two components on loops that include one verified on views other than the keyframes "
                  "(--loop-views) only when the free-space check compared at least this many submaps on each side; "
                  "with fewer the link is proposed again as the sides grow, and at the end of the run on the views "
                  "there are (0: at the first check)")
      ->capture_default_str();
  cmd->add_option("--pcm-agent-wide", o.server.linker.pcm_agent_wide,
                  "Linking: inside a linked map, a loop that does not agree with the map also faces every loop (in "
                  "the graph or waiting) of each of its two agents, with any agent, not only those between its own "
                  "two agents")
      ->capture_default_str();
  cmd->add_option("--pcm-drift", o.server.linker.pcm_drift,
                  "Linking: inside a linked map, PCM's tolerances for two loops grow by this share per submap "
                  "between their ends on an agent (the drift between them; 0: fixed tolerances)")
      ->capture_default_str();
  cmd->add_option("--refused-link-retry", o.server.linker.refused_retry_submaps,
                  "Linking: the loops of a link the free-space check refused wait, and the link is proposed again "
                  "once its two sides together hold this many submaps more (0: they are rejected for good)")
      ->capture_default_str();
  cmd->add_option("--link-consensus", o.server.linker.clique_consensus,
                  "Linking: check a link between two maps, and make it, at the Sim(3) that fits every loop of its "
                  "clique, not at its newest loop's (true or false)")
      ->capture_default_str();
  cmd->add_option("--undo-ambiguous-links", o.server.linker.undo_ambiguous_links,
                  "Undo a link when loops that contradict it form a clique as large as its loops in the graph, "
                  "while no third side has joined (true or false; off by default, see docs/benchmarks.md)")
      ->capture_default_str();
  cmd->add_option("--link-ambiguity-ratio", o.server.linker.ambiguity_ratio,
                  "Two sides with competing cliques of loops link only when the larger holds this many times the "
                  "loops of the other (1: any majority, the default; 2 with --undo-ambiguous-links true)")
      ->capture_default_str();
  cmd->add_option("--link-max-rotation", o.server.linker.max_rotation_deg,
                  "Loop consistency (PCM): largest rotation between two loops' hypotheses (degrees)")
      ->capture_default_str();
  cmd->add_option("--link-max-translation", o.server.linker.max_translation_relative,
                  "Loop consistency (PCM): largest distance between two loops' hypotheses, relative to the depth")
      ->capture_default_str();
  cmd->add_option("--link-max-scale", o.server.linker.max_scale_ratio,
                  "Loop consistency (PCM): largest |log| scale ratio between two loops' hypotheses")
      ->capture_default_str();
  cmd->add_option("--free-space-tolerance", o.server.free_space.tolerance,
                  "Link validation: depth tolerance (relative) of the free-space test")
      ->capture_default_str();
  cmd->add_option("--free-space-max-violation", o.server.free_space.max_violation,
                  "Link validation: largest share of points in another view's free space")
      ->capture_default_str();
  cmd->add_option("--free-space-max-view-violation", o.server.free_space.max_view_violation,
                  "Link validation: largest share of the other side's points in one view's free space")
      ->capture_default_str();
  cmd->add_option("--free-space-max-views", o.server.free_space.max_views,
                  "Link validation: submaps per side nearest to the loop that take part")
      ->capture_default_str();
  cmd->add_option("--free-space-depth-width", o.server.free_space.depth_width,
                  "Link validation: keyframe depth maps travel and are compared at most this wide (0 = as predicted)")
      ->capture_default_str();
  cmd->add_option("--free-space-other-views", o.server.free_space.use_other_views,
                  "Link validation: also compare in the other views of each submap (--loop-views; their coarse "
                  "depth), true or false (off by default: docs/benchmarks.md, \"Several views per submap\")")
      ->capture_default_str();
  cmd->add_option("--free-space-self-margin", o.server.free_space.self_margin,
                  "Link validation: pooled limit max(--free-space-max-violation, this + the larger side's own "
                  "violation) (0 = off)")
      ->capture_default_str();
  cmd->add_option("--free-space-min-confidence-quantile", o.server.free_space.min_confidence_quantile,
                  "Link validation: only points at or above this quantile of their submap's confidence (0 = all)")
      ->capture_default_str();
  args->tau_loop_option = cmd->add_option("--tau-loop", o.server.loop.database.tau_loop,
                                          "Loop score threshold in [0, 1] (with --descriptor salad: 0.70 unless given)")
      ->capture_default_str();
  cmd->add_option("--loop-inlier-threshold", o.server.loop.verification.inlier_threshold_relative,
                  "Geometric verification: RANSAC inlier distance, relative to the query's median depth")
      ->capture_default_str();
  cmd->add_option("--loop-depth-tolerance", o.server.loop.verification.depth_tolerance,
                  "Geometric verification: relative depth difference that still agrees in the dense check")
      ->capture_default_str();
  cmd->add_option("--loop-min-consistency", o.server.loop.verification.min_depth_consistency,
                  "Geometric verification: share of agreeing pixels the dense check needs")
      ->capture_default_str();
  cmd->add_flag("--calibrate-information", o.server.calibrate_information,
                "Pose graph: at the end, rescale each edge type's informations by its variance factor until "
                "they fit (variance component estimation)");
  cmd->add_option("--loop-information-points", o.server.loop.verification.information_effective_points,
                  "Loop edges: correspondences counted as independent in the information matrix")
      ->capture_default_str();
  cmd->add_option("--merge-information-points", o.pipeline.aligner.information_effective_points,
                  "Intra-agent merge edges: correspondences counted as independent in the information matrix")
      ->capture_default_str();
  cmd->add_option("--loop-inliers", o.server.loop.verification.min_inliers,
                  "Geometric verification: minimum RANSAC inliers")
      ->capture_default_str();
  cmd->add_option("--loop-guided-min-inliers", o.server.loop.verification.guided_min_inliers,
                  "Geometric verification: below --loop-inliers but with at least this many inliers, match again "
                  "near RANSAC's model and count again (0: off)")
      ->capture_default_str();
  cmd->add_option("--orb-features", o.server.loop.orb.max_features, "ORB features per keyframe")
      ->capture_default_str();
  cmd->add_option("--loop-views", o.server.loop.orb.views,
                  "Loops: views per submap with features (the keyframe and the frames shared with the neighbouring "
                  "windows); verification tries every pair of views when the keyframes fail (1: keyframes only)")
      ->capture_default_str();
  cmd->add_option("--http", args->http,
                  "Serve the live 3D view on HOST:PORT while the agents run (e.g. 127.0.0.1:8080; port 0: any)");
  cmd->add_option("--http-port-file", args->http_port_file, "--http: write the port to this file once listening");
  cmd->add_option("--export", args->export_format,
                  "Also write the map as OUT/global.glb (glb: points, trajectories, cameras for glTF viewers)");
  cmd->add_flag("--no-eval", args->no_eval,
                "Do not evaluate against the dataset's ground truth (when it has any)");
  cmd->add_flag("--quiet", args->quiet, "No progress bar");
  cmd->add_flag("--overwrite", args->overwrite,
                "Replace a previous run in --out (its own files only; other files are left alone)");
  cmd->add_flag("--skip-bad-agents", args->skip_bad_agents,
                "Leave out (with a warning) agent folders that cannot be read, instead of failing");
  cmd->callback([args] { RunCommand(args.get()); });
}

}  // namespace magist3r::cli
