// `magist3r eval --gt DATASET --est RUN_DIR [--align sim3|se3|none] [--out DIR]`:
// trajectory and reconstruction metrics of a run against a dataset's ground
// truth, and loop precision/recall when run.json lists the map server's
// keyframes; writes metrics.json, metrics.md and report.html.
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "magist3r/eval/evaluate_run.h"
#include "magist3r/eval/report.h"
#include "magist3r/exe/commands.h"
#include "magist3r/io/dataset.h"
#include "magist3r/util/check.h"
#include "magist3r/util/strings.h"
#include "magist3r/util/timer.h"

namespace magist3r::cli {

namespace {
namespace fs = std::filesystem;
struct EvalArgs {
  std::string gt, est, out, align = "sim3", assoc = "timestamp", format = "auto";
  std::string gt_cloud = "auto";
  std::string agents = "auto";
  bool no_recon = false, no_loops = false, skip_bad_agents = false;
  EvalOptions options;
};
// --agents: names, "all" (every ground-truth agent) or "auto" (every agent
// RUN_DIR/run.json lists, in the world frame or not; without run.json every
// ground-truth agent).
std::vector<std::string> ResolveAgents(const std::string& value, const std::string& run_dir) {
  std::vector<std::string> names;
  if (value == "all") return names;
  if (value == "auto") {
    const std::filesystem::path run_json = std::filesystem::path(run_dir) / "run.json";
    std::error_code ec;
    if (!std::filesystem::exists(run_json, ec)) return names;
    MAGIST3R_REQUIRE(std::filesystem::is_regular_file(run_json, ec), run_json.string(),
                     ": not a regular file");  // a FIFO would block
    std::ifstream in(run_json);
    if (!in) return names;
    nlohmann::json j;
    try {
      in >> j;
    } catch (const std::exception& e) {
      ThrowError(run_json.string(), ": not valid JSON (", e.what(), ")");
    }
    if (j.is_object() && j.contains("agents") && j["agents"].is_object())
      for (const auto& [name, agent] : j["agents"].items()) names.push_back(name);
    return names;
  }
  for (const std::string& a : Split(value, ','))
    if (!Trim(a).empty()) names.push_back(Trim(a));
  MAGIST3R_REQUIRE(!names.empty(), "--agents: no agent named in '", value, "'");
  return names;
}

}  // namespace

void AddEvalCommand(CLI::App& app) {
  auto args = std::make_shared<EvalArgs>();
  EvalOptions& o = args->options;
  auto* cmd = app.add_subcommand(
      "eval", "Evaluate a run against ground truth (ATE/RPE, accuracy/completeness/F-score)");
  cmd->add_option("--gt", args->gt, "Ground-truth dataset (any layout OpenDataset reads)")
      ->required();
  cmd->add_option("--est", args->est,
                  "Run folder: <agent>.tum per agent and map.ply or global.ply")
      ->required();
  cmd->add_option("--out", args->out, "Output folder (default: the run folder)");
  cmd->add_option("--align", args->align, "Alignment: sim3 (with scale), se3 or none")
      ->capture_default_str();
  cmd->add_option("--format", args->format, "Dataset layout (auto, replica, aria, tum, ...)")
      ->capture_default_str();
  cmd->add_option("--assoc", args->assoc,
                  "Pose association: timestamp (nearest within --max-dt) or index (the "
                  "timestamp column holds frame indices)")
      ->capture_default_str();
  cmd->add_option("--max-dt", o.association.max_time_difference,
                  "Largest timestamp difference for a match, seconds")
      ->capture_default_str();
  cmd->add_option("--rpe-delta", o.trajectory.rpe_delta, "RPE step, in associated poses")
      ->capture_default_str();
  cmd->add_flag("--no-recon", args->no_recon, "Evaluate trajectories only");
  cmd->add_option("--agents", args->agents,
                  "Agents to score: comma-separated names, 'all', or 'auto' (every agent the run's "
                  "run.json lists, linked to the world frame or not; else all). An agent outside "
                  "the world frame counts as uncovered")
      ->capture_default_str();
  cmd->add_option("--gt-cloud", args->gt_cloud,
                  "GT cloud: auto (DATASET/gt_points.ply if present, else depth), depth, ply")
      ->capture_default_str();
  cmd->add_option("--gt-frame-stride", o.gt_cloud.frame_stride,
                  "GT cloud from depth: every k-th frame")
      ->capture_default_str();
  cmd->add_option("--gt-pixel-stride", o.gt_cloud.pixel_stride,
                  "GT cloud from depth: every k-th pixel")
      ->capture_default_str();
  cmd->add_option("--gt-voxel", o.gt_cloud.voxel_size, "GT cloud voxel size, metres")
      ->capture_default_str();
  cmd->add_option("--gt-max-depth", o.gt_cloud.max_depth, "GT cloud: ignore depth above (0: none)")
      ->capture_default_str();
  cmd->add_option("--est-voxel", o.est_voxel_size,
                  "Voxel-downsample the estimated cloud first, metres (0: no)")
      ->capture_default_str();
  cmd->add_option("--completion-threshold", o.reconstruction.completion_threshold,
                  "Completion ratio threshold, metres")
      ->capture_default_str();
  cmd->add_option("--fscore-threshold", o.reconstruction.fscore_threshold,
                  "Precision/recall/F-score threshold, metres")
      ->capture_default_str();
  cmd->add_option("--threads", o.reconstruction.num_threads, "Threads (0: all cores)")
      ->capture_default_str();
  cmd->add_flag("--no-loops", args->no_loops,
                "Do not score the run's loops (by default: when RUN_DIR/run.json lists the map "
                "server's keyframes)");
  cmd->add_option("--loop-overlap", o.loops.min_overlap,
                  "Ground-truth view overlap that makes two keyframes a true loop, in (0, 1]")
      ->capture_default_str();
  cmd->add_flag("--skip-bad-agents", args->skip_bad_agents,
                "Leave out (with a warning) ground-truth agent folders that cannot be read");
  cmd->callback([args] {
    // The inputs first, each named as the user wrote it.
    {
      std::error_code ec;
      MAGIST3R_REQUIRE(fs::exists(args->gt, ec), "--gt ", args->gt, ": not found (expected the dataset)");
      const fs::file_status st = fs::status(args->est, ec);
      MAGIST3R_REQUIRE(fs::exists(st), "--est ", args->est, ": not found (expected the run folder)");
      MAGIST3R_REQUIRE(fs::is_directory(st), "--est ", args->est,
                       " is a file; expected the run folder that holds <agent>.tum and global.ply");
    }
    MAGIST3R_REQUIRE(args->options.reconstruction.num_threads >= 0 &&
                         args->options.reconstruction.num_threads <= 1024,
                     "--threads must be in [0, 1024], got ", args->options.reconstruction.num_threads);
    MAGIST3R_REQUIRE(args->options.trajectory.rpe_delta >= 1 && args->options.trajectory.rpe_delta <= 1000000,
                     "--rpe-delta must be in [1, 1000000], got ", args->options.trajectory.rpe_delta);
    EvalOptions options = args->options;
    options.trajectory.alignment = ParseAlignmentMode(args->align, "--align");
    options.association.mode = ParseAssociationMode(args->assoc, "--assoc");
    options.gt_cloud_source = args->gt_cloud;
    options.evaluate_reconstruction = !args->no_recon;
    options.evaluate_loops = !args->no_loops;
    MAGIST3R_REQUIRE(args->gt_cloud == "auto" || args->gt_cloud == "depth" ||
                         args->gt_cloud == "ply",
                     "--gt-cloud: unknown source '", args->gt_cloud,
                     "' (expected auto, depth or ply)");
    options.agents = ResolveAgents(args->agents, args->est);
    options.Check();
    Timer timer;
    DatasetOptions dataset_options;
    dataset_options.format = args->format;
    dataset_options.skip_bad_agents = args->skip_bad_agents;
    const std::unique_ptr<Dataset> dataset = OpenDataset(args->gt, dataset_options);
    for (const std::string& skipped : dataset->skipped_agents)
      std::fprintf(stderr, "magist3r eval: warning: %s; skipped (--skip-bad-agents)\n", skipped.c_str());
    const EvalResult result = EvaluateRun(*dataset, args->est, options);
    const std::string out = args->out.empty() ? args->est : args->out;
    WriteEvalReports(result, out);
    std::printf("%s\n", MetricsMarkdown(result).c_str());
    std::printf("%s\n", CoverageSummaryLine(result).c_str());
    const std::string loops = LoopSummaryLine(result);
    if (!loops.empty()) std::printf("%s\n", loops.c_str());
    const std::filesystem::path o(out);
    std::printf("wrote %s, %s, %s (%.1f s)\n", (o / "metrics.json").string().c_str(),
                (o / "metrics.md").string().c_str(), (o / "report.html").string().c_str(),
                timer.Seconds());
  });
}

}  // namespace magist3r::cli
