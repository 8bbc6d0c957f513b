// `magist3r demo`: the built-in default job. Generates a two-agent apartment
// (exact ground truth), reconstructs both agents with the simulated
// point-map source (windows -> submaps -> merging -> loops across agents ->
// pose graph), evaluates against the ground truth and writes the report.
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "magist3r/eval/evaluate_run.h"
#include "magist3r/eval/report.h"
#include "magist3r/exe/commands.h"
#include "magist3r/io/dataset.h"
#include "magist3r/map/reconstruction.h"
#include "magist3r/synthetic/simulate.h"
#include "magist3r/util/check.h"
#include "magist3r/util/timer.h"

namespace magist3r::cli {
namespace {

namespace fs = std::filesystem;

struct DemoArgs {
  std::string out = "out/demo";
  int frames = 600;
  int width = 320;
  int height = 180;
  int agents = 2;
  int rooms = 2;
  std::uint64_t seed = 5;
  bool quiet = false;
};

// True if DIR holds a finished dataset generated with exactly `params`.
bool SameDataset(const fs::path& dir, const nlohmann::json& params) {
  std::ifstream in(dir / "scene.json");
  if (!in || !fs::exists(dir / "gt_points.ply")) return false;
  try {
    nlohmann::json j;
    in >> j;
    return j.contains("parameters") && j["parameters"] == params;
  } catch (const std::exception&) {
    return false;
  }
}

}  // namespace

void AddDemoCommand(CLI::App& app) {
  auto args = std::make_shared<DemoArgs>();
  auto* cmd = app.add_subcommand(
      "demo", "The built-in default job: generate a multi-agent scene, reconstruct it, evaluate");
  cmd->add_option("--out", args->out, "Output folder (scene/ and run/ inside)")->capture_default_str();
  cmd->add_option("--frames", args->frames, "Frames per agent")->capture_default_str();
  cmd->add_option("--agents", args->agents, "Agents")->capture_default_str();
  cmd->add_option("--rooms", args->rooms, "Rooms of the apartment")->capture_default_str();
  cmd->add_option("--width", args->width, "Image width")->capture_default_str();
  cmd->add_option("--height", args->height, "Image height")->capture_default_str();
  cmd->add_option("--seed", args->seed, "Scene and trajectory seed")->capture_default_str();
  cmd->add_flag("--quiet", args->quiet, "No progress bars");
  cmd->callback([args] {
    const Timer total;
    const fs::path out(args->out);
    const fs::path scene_dir = out / "scene", run_dir = out / "run";

    synthetic::SimulateOptions sim;
    sim.scene.type = "apartment";
    sim.scene.num_rooms = args->rooms;
    sim.scene.seed = args->seed;
    sim.trajectory.num_agents = args->agents;
    sim.trajectory.num_frames = args->frames;
    sim.trajectory.overlap = 0.6;
    sim.trajectory.seed = args->seed;
    sim.width = args->width;
    sim.height = args->height;
    sim.hfov_deg = 90;
    sim.progress = !args->quiet;
    sim.Check();
    std::printf("[1/3] scene: %d agents x %d frames in a %d-room apartment, %dx%d -> %s\n",
                args->agents, args->frames, args->rooms, args->width, args->height,
                scene_dir.string().c_str());
    std::fflush(stdout);
    if (SameDataset(scene_dir, synthetic::ParametersToJson(sim))) {
      std::printf("      (already generated with these parameters; reused)\n");
    } else {
      synthetic::SimulateDataset(sim, scene_dir.string());
    }

    std::printf("[2/3] reconstruct: simulated VGGT-like source, overlap merging, loops, pose graph\n");
    std::fflush(stdout);
    const auto dataset = OpenDataset(scene_dir.string());
    RunOptions run;
    run.pipeline.progress = !args->quiet;
    const RunResult result = ReconstructAgents(*dataset, {"all"}, run);
    WriteRunOutputs(run_dir.string(), result, run,
                    {{"dataset", scene_dir.string()}, {"source", "simulated"}, {"demo", true}});
    std::printf("%s", RunSummary(result).c_str());

    std::printf("[3/3] evaluate against the ground truth\n");
    std::fflush(stdout);
    // Every agent is scored; one left outside the world frame counts as
    // uncovered.
    const EvalResult metrics = EvaluateRun(*dataset, run_dir.string(), EvalOptions());
    WriteEvalReports(metrics, run_dir.string());
    std::printf("%s\n%s\n", MetricsMarkdown(metrics).c_str(), CoverageSummaryLine(metrics).c_str());
    std::printf("demo done in %.0f s\n  report:  %s\n  map:     %s\n  metrics: %s\n", total.Seconds(),
                (run_dir / "report.html").string().c_str(), (run_dir / "global.ply").string().c_str(),
                (run_dir / "metrics.json").string().c_str());
  });
}

}  // namespace magist3r::cli
