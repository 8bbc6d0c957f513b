// `magist3r simulate`: a synthetic multi-agent dataset in the ReplicaMultiagent
// layout, with exact ground truth.
//
//   DIR/camera.json              {"width","height","fx","fy","cx","cy","depth_scale":6553.5}
//   DIR/agent_K/results/frame%06d.jpg   RGB, JPEG quality 95
//   DIR/agent_K/results/depth%06d.png   16-bit z-depth, metres * 6553.5, 0 = invalid
//   DIR/agent_K/traj.txt         one line per frame: 16 numbers, the row-major
//                                4x4 world_from_cam (OpenCV camera axes)
//   DIR/scene.json               every parameter (seed included) under
//                                "parameters", plus a description of the scene
//   DIR/gt_points.ply            the visible surface: GT depth of every k-th
//                                frame back-projected, voxel-averaged, coloured
//   DIR/overlap.json             per agent the fraction of its observed surface
//                                voxels that another agent observed too, and the
//                                pairwise matrix; under "covisibility" the
//                                agents' co-visible frames (covisibility.h):
//                                per agent the share of its measured frames
//                                with a co-visible frame of another agent
//                                ("share"), per pair the co-visible frame pairs
//                                ("pair_frames") and shares ("pair_share"), and
//                                the co-visibility graph ("graph": "edges",
//                                "connected", "component" per agent,
//                                "linked_to_first": the agents joined to
//                                agent_0 through co-visible frames)
//   DIR/map.png                  top-down map with the agents' paths
//   DIR/preview.png              two agents' views of one place (RGB | depth)
//
// World frame: metres, z up, floor at z = 0. Same options give the same bytes.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "magist3r/geometry/camera.h"
#include "magist3r/synthetic/covisibility.h"
#include "magist3r/synthetic/renderer.h"
#include "magist3r/synthetic/scene.h"
#include "magist3r/synthetic/trajectory.h"

namespace magist3r::synthetic {

struct SimulateOptions {
  SceneOptions scene;
  TrajectoryOptions trajectory;
  RenderOptions render;
  // Image size and horizontal field of view (degrees); `focal` > 0 (pixels)
  // overrides the field of view (fx = fy = focal, centred principal point).
  int width = 640;
  int height = 360;
  double hfov_deg = 90.0;
  double focal = 0.0;
  // Write depth with RGB-D sensor noise (the GT points and overlap always use
  // noise-free depth).
  bool depth_noise = false;
  DepthNoiseOptions noise;
  // Per-frame exposure change: standard deviation of the natural log of the
  // exposure factor, which drifts smoothly over time (0 = fixed exposure).
  double exposure_variation = 0.0;
  // Every k-th frame of every agent goes into gt_points.ply and the voxel
  // figures of overlap.json (co-visibility: trajectory.covisibility).
  int gt_frame_stride = 10;
  // Voxel sizes (metres) of gt_points.ply and of the overlap figures.
  double gt_voxel = 0.01;
  double overlap_voxel = 0.05;
  int jpeg_quality = 95;
  // Name of the preset the options came from ("" = none); recorded only.
  std::string preset;
  // Draw a progress bar on stderr.
  bool progress = true;

  void Check() const;  // throws magist3r::Error naming the bad option
  PinholeCamera Camera() const;
};

// Sets the options of a preset: "replica-like" (2 agents, 1200x680, f=600,
// a single room; with more --rooms the multi-room variant) or "aria-like"
// (3 agents, 512x512, f=280, 3 rooms, head-worn motion, exposure changes).
// Both make the agents meet (trajectory.view_overlap, see simulate.cc).
// Throws magist3r::Error naming the known presets for any other name.
void ApplyPreset(const std::string& name, SimulateOptions* options);
std::vector<std::string> PresetNames();

// Every parameter that determines the output (scene.json "parameters").
nlohmann::json ParametersToJson(const SimulateOptions& options);

// Voxel keys of surface points (for overlap figures): sorted and unique.
using VoxelSet = std::vector<std::uint64_t>;
struct OverlapReport {
  // fraction[i]: share of agent i's voxels that some other agent observed.
  std::vector<double> fraction;
  // pairwise[i][j]: share of agent i's voxels that agent j observed.
  std::vector<std::vector<double>> pairwise;
  std::vector<std::size_t> voxels;  // voxels per agent
};
OverlapReport ComputeOverlap(const std::vector<VoxelSet>& agent_voxels);

// Adds the voxel keys (voxel size 1 / inv_voxel) of the surface points of a
// z-depth map seen from `world_from_cam`, using every `pixel_stride`-th pixel
// along each axis; `keys` is left sorted and unique.
void AddObservedVoxels(const DepthImage& depth, const PinholeCamera& camera,
                       const Rigid3d& world_from_cam, double inv_voxel, int pixel_stride,
                       VoxelSet* keys);
// The voxels of the surface seen by every `frame_stride`-th pose (rendered
// noise-free), as SimulateDataset measures them for overlap.json.
VoxelSet ObservedVoxels(const Renderer& renderer, const PinholeCamera& camera,
                        const std::vector<Rigid3d>& world_from_cam, int frame_stride,
                        double voxel, const RenderOptions& options = {});
// Pixel stride used for ground-truth sampling: about one sample per 1/300 of
// the focal length (1 for f < 600).
int GroundTruthPixelStride(const PinholeCamera& camera);

// overlap.json's "covisibility" section.
nlohmann::json CovisibilityToJson(const CovisibilityReport& report, const TrajectoryOptions& options);

struct SimulateSummary {
  int num_agents = 0;
  int frames_per_agent = 0;
  std::size_t gt_points = 0;
  double render_seconds = 0;      // wall time spent rendering
  double render_cpu_seconds = 0;  // CPU time of all threads while rendering
  double total_seconds = 0;
  OverlapReport overlap;
  CovisibilityReport covisibility;
  // Look-alike scenes: each pair of agents against the false hypothesis
  // (covisibility.h); empty without look-alike rooms.
  std::vector<LookAlikeContrast> look_alike;
};

// Checks `out_dir` (see CheckOutputFolder), generates the scene and the
// trajectories, then renders and writes everything. Throws magist3r::Error
// before writing anything if the options are bad, there are more agents than
// rooms, or the folder holds a different dataset.
SimulateSummary SimulateDataset(const SimulateOptions& options, const std::string& out_dir);

// The rule for an existing output folder: a missing or empty folder is fine;
// a folder whose scene.json has the same parameters is regenerated in place;
// anything else (a different scene.json, or files but no scene.json) throws
// magist3r::Error naming the folder. Returns true if the folder already held
// this same dataset.
bool CheckOutputFolder(const std::string& out_dir, const nlohmann::json& parameters);

}  // namespace magist3r::synthetic
