// `magist3r simulate`: writes a synthetic multi-agent dataset (procedural
// indoor scene, agent walks, ray-cast RGB and depth, exact ground truth) in the
// ReplicaMultiagent layout. See synthetic/simulate.h for the output format.
#include <cstdio>
#include <string>

#include <CLI/CLI.hpp>

#include "magist3r/exe/commands.h"
#include "magist3r/synthetic/simulate.h"
#include "magist3r/util/check.h"

namespace magist3r::cli {

namespace {

struct SimulateArgs {
  std::string scene = "apartment";
  std::string preset;
  std::string out;
  int rooms = 3;
  int agents = 2;
  int frames = 300;
  int width = 640;
  int height = 360;
  double hfov = 90.0;
  double focal = 0.0;
  unsigned long long seed = 0;
  double overlap = 0.3;
  double view_overlap = 0.0;
  bool allow_disconnected = false;
  int covis_stride = 5;
  bool depth_noise = false;
  double exposure = -1.0;
  bool look_alike = false;
  bool no_corridors = false;
  int supersample = 1;
  bool no_shadows = false;
  double fps = 30.0;
  double speed = 1.0;
  bool no_return = false;
  int gt_stride = 10;
  double gt_voxel = 0.01;  // well below the 2 cm F-score threshold
  int threads = 0;
  bool quiet = false;
};

}  // namespace

void AddSimulateCommand(CLI::App& app) {
  auto args = std::make_shared<SimulateArgs>();
  auto* cmd = app.add_subcommand(
      "simulate", "Generate a synthetic multi-agent dataset (ReplicaMultiagent layout)");
  cmd->add_option("--out", args->out, "Output folder")->required();
  auto* o_scene = cmd->add_option("--scene", args->scene, "apartment or office");
  auto* o_preset =
      cmd->add_option("--preset", args->preset, "replica-like or aria-like (explicit options win)");
  auto* o_rooms = cmd->add_option("--rooms", args->rooms,
                                  "Rooms (apartment) or desk zones (office), 1-6");
  auto* o_agents = cmd->add_option("--agents", args->agents, "Number of agents (at most 2 per room)");
  cmd->add_option("--frames", args->frames, "Frames per agent");
  auto* o_width = cmd->add_option("--width", args->width, "Image width");
  auto* o_height = cmd->add_option("--height", args->height, "Image height");
  auto* o_hfov = cmd->add_option("--hfov", args->hfov, "Horizontal field of view (degrees)");
  auto* o_focal = cmd->add_option("--focal", args->focal, "Focal length in pixels (overrides --hfov)");
  cmd->add_option("--seed", args->seed, "Random seed (scene and trajectories)");
  auto* o_overlap = cmd->add_option(
      "--overlap", args->overlap,
      "Fraction of each agent's walk on the tour shared by all agents (0-1); not with --view-overlap");
  auto* o_view = cmd->add_option(
      "--view-overlap", args->view_overlap,
      "Target share (0.05-0.95) of each agent's frames co-visible with a frame of another agent: the "
      "agents follow stretches of each other's walks instead of the tour (0 = off)");
  cmd->add_flag("--allow-disconnected", args->allow_disconnected,
                "With --view-overlap, accept agents that cannot be linked through co-visible frames");
  cmd->add_option("--covis-stride", args->covis_stride,
                  "Every k-th frame is measured for co-visibility (overlap.json)")
      ->capture_default_str();
  cmd->add_flag("--depth-noise", args->depth_noise, "RGB-D sensor noise on the written depth");
  auto* o_exposure = cmd->add_option("--exposure-variation", args->exposure,
                                     "Per-frame exposure change (std of log exposure, 0 = off)");
  cmd->add_flag("--look-alike", args->look_alike, "Make two rooms look alike");
  cmd->add_flag("--no-corridors", args->no_corridors, "Join rows of rooms directly, not by a corridor");
  cmd->add_option("--supersample", args->supersample, "Antialiasing: 1 or 2 (2x2 rays per pixel)");
  cmd->add_flag("--no-shadows", args->no_shadows, "Do not cast shadow rays");
  cmd->add_option("--fps", args->fps, "Frames per second of the video");
  cmd->add_option("--speed", args->speed, "Mean walking speed (m/s)");
  cmd->add_flag("--no-return", args->no_return, "Do not walk back towards the start at the end");
  cmd->add_option("--gt-stride", args->gt_stride, "Every k-th frame goes into gt_points/overlap");
  cmd->add_option("--gt-voxel", args->gt_voxel, "Voxel size of gt_points.ply (m)")->capture_default_str();
  cmd->add_option("--threads", args->threads, "Render threads (0 = all cores)");
  cmd->add_flag("--quiet", args->quiet, "No progress bar");
  cmd->callback([args, o_scene, o_preset, o_rooms, o_agents, o_width, o_height, o_hfov, o_focal,
                 o_exposure, o_overlap, o_view] {
    (void)o_scene;
    synthetic::SimulateOptions opt;
    if (o_preset->count() > 0) synthetic::ApplyPreset(args->preset, &opt);
    opt.scene.type = args->scene;
    if (o_rooms->count() > 0 || o_preset->count() == 0) opt.scene.num_rooms = args->rooms;
    if (o_agents->count() > 0 || o_preset->count() == 0) opt.trajectory.num_agents = args->agents;
    if (o_width->count() > 0 || o_preset->count() == 0) opt.width = args->width;
    if (o_height->count() > 0 || o_preset->count() == 0) opt.height = args->height;
    if (o_hfov->count() > 0) {
      opt.hfov_deg = args->hfov;
      opt.focal = 0;
    }
    if (o_focal->count() > 0) opt.focal = args->focal;
    if (o_exposure->count() > 0) opt.exposure_variation = args->exposure;
    opt.scene.seed = args->seed;
    opt.scene.look_alike = args->look_alike;
    opt.scene.corridors = !args->no_corridors;
    opt.trajectory.seed = args->seed;
    opt.trajectory.num_frames = args->frames;
    MAGIST3R_REQUIRE(o_overlap->count() == 0 || o_view->count() == 0,
                     "--overlap and --view-overlap: give one of them (--overlap sets the tour shared "
                     "by all agents, --view-overlap replaces the tour by agents following each other)");
    opt.trajectory.overlap = args->overlap;
    // Explicit options win over the preset: --overlap turns the preset's
    // view overlap off.
    if (o_view->count() > 0) opt.trajectory.view_overlap = args->view_overlap;
    else if (o_overlap->count() > 0) opt.trajectory.view_overlap = 0;
    opt.trajectory.allow_disconnected = args->allow_disconnected;
    opt.trajectory.covisibility.frame_stride = args->covis_stride;
    opt.trajectory.fps = args->fps;
    opt.trajectory.speed = args->speed;
    opt.trajectory.return_to_start = !args->no_return;
    opt.depth_noise = args->depth_noise;
    opt.render.supersample = args->supersample;
    opt.render.shadows = !args->no_shadows;
    opt.render.num_threads = args->threads;
    opt.gt_frame_stride = args->gt_stride;
    opt.gt_voxel = args->gt_voxel;
    opt.progress = !args->quiet;
    const synthetic::SimulateSummary s = synthetic::SimulateDataset(opt, args->out);
    std::printf("wrote %s: %d agents x %d frames, %zu ground-truth points\n", args->out.c_str(),
                s.num_agents, s.frames_per_agent, s.gt_points);
    const double n = static_cast<double>(s.num_agents) * s.frames_per_agent;
    std::printf("rendering %.1f frames/s (%.2f s wall), %.1f ms CPU per frame; total %.2f s\n",
                s.render_seconds > 0 ? n / s.render_seconds : 0.0, s.render_seconds,
                1000.0 * s.render_cpu_seconds / n, s.total_seconds);
    const synthetic::CovisibilityReport& c = s.covisibility;
    for (int a = 0; a < s.num_agents; ++a)
      std::printf("  agent_%d: %zu surface voxels, %.1f%% also seen by another agent; %.1f%% of its "
                  "frames co-visible with another agent's\n",
                  a, s.overlap.voxels[a], 100.0 * s.overlap.fraction[a], 100.0 * c.share[a]);
    std::string edges;
    for (const auto& [i, j] : c.edges) edges += " " + std::to_string(i) + "-" + std::to_string(j);
    std::printf("co-visibility graph: %s; %zu of %d agents linked to agent_0; edges:%s\n",
                c.connected ? "connected" : "NOT connected", c.linked_to_first.size(), s.num_agents,
                edges.empty() ? " none" : edges.c_str());
  });
}

}  // namespace magist3r::cli
