// Datasets: a list of agents, each a sequence of frames with timestamps, RGB,
// optional depth, optional ground-truth `world_from_cam` and intrinsics.
// Readers for each layout implement AgentSequence; OpenDataset picks one.
#pragma once

#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "magist3r/geometry/camera.h"
#include "magist3r/geometry/rigid3d.h"
#include "magist3r/io/image.h"

namespace magist3r {

// One agent's frames. Frames are indexed 0..NumFrames()-1 after any stride the
// reader applied. Read* throw magist3r::Error naming the file and the problem.
class AgentSequence {
 public:
  virtual ~AgentSequence() = default;

  virtual std::string name() const = 0;
  virtual int NumFrames() const = 0;
  // Seconds; readers without timestamps use frame_index / fps.
  virtual double Timestamp(int frame) const = 0;
  virtual PinholeCamera Camera() const = 0;
  virtual bool HasDepth() const = 0;
  virtual bool HasGroundTruth() const = 0;
  // Camera-to-world pose (OpenCV camera axes), when the dataset has it.
  virtual std::optional<Rigid3d> GroundTruthWorldFromCam(int frame) const = 0;
  virtual RgbImage ReadRgb(int frame) const = 0;
  // Throws if the sequence has no depth.
  virtual DepthImage ReadDepth(int frame) const = 0;
  // Human-readable origin of a frame for messages, e.g. ".../results/frame000012.jpg".
  virtual std::string FrameSource(int frame) const = 0;
};

struct DatasetOptions {
  // Layout: "auto" (detect), "replica", "aria", "tum", "images", "video".
  std::string format = "auto";
  // Keep every `stride`-th frame of the source (>= 1).
  int stride = 1;
  // For "images" and "video": frames per second used to make timestamps (a
  // video uses its container's rate when it reports one), and the camera when
  // none is known (horizontal field of view in degrees).
  double fps = 30.0;
  double default_hfov_deg = 60.0;
  // For "tum": maximum |t_rgb - t_depth| (and to ground truth) in seconds.
  double tum_max_time_difference = 0.02;
  // Replica/Aria: an agent folder that cannot be read (results/ a file, an
  // unreadable folder, bad frames or poses) is an error naming it; with this
  // set it is left out with a warning and listed in Dataset::skipped_agents.
  bool skip_bad_agents = false;
  // For "ase": the side of the upright pinhole camera the fisheye frames are
  // rectified into (the fisheye's focal length scaled by side / 512).
  int ase_size = 512;

  void Check() const;
};

struct Dataset {
  std::string root;
  std::string format;
  std::vector<std::unique_ptr<AgentSequence>> agents;
  // Agents left out by DatasetOptions::skip_bad_agents, each with the reason.
  std::vector<std::string> skipped_agents;

  // The agent with this name; throws naming the known agents otherwise.
  const AgentSequence& Agent(const std::string& name) const;
};

// Opens the dataset at `path` (a folder, or a video file for "video"). The
// formats and their layouts are described in io/dataset_formats.h.
std::unique_ptr<Dataset> OpenDataset(const std::string& path, const DatasetOptions& options = {});

}  // namespace magist3r
