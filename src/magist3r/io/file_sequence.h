// An AgentSequence whose frames are image files on disk (RGB, optional 16-bit
// depth PNG, optional ground-truth pose per frame). The Replica/Aria, TUM and
// image-folder readers build one of these.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "magist3r/io/dataset.h"

namespace magist3r {

struct FileFrame {
  double timestamp = 0;
  std::string rgb_path;
  std::string depth_path;  // empty: no depth for this frame
  std::optional<Rigid3d> world_from_cam;
};

class FileSequence : public AgentSequence {
 public:
  // `depth_scale`: metres = depth PNG value / depth_scale. Depth is available
  // when every frame has a depth path. Frames must not be empty.
  FileSequence(std::string name, PinholeCamera camera, double depth_scale,
               std::vector<FileFrame> frames);
  // RGB-D whose colour images have their own intrinsics (ScanNet: 1296x968
  // colour, 640x480 depth, registered: one centre and orientation): ReadRgb
  // resamples the colour image into `camera` (bilinear, each depth pixel's
  // ray projected into the colour camera; black outside it).
  void SetRgbCamera(const PinholeCamera& rgb_camera) { rgb_camera_ = rgb_camera; }

  std::string name() const override { return name_; }
  int NumFrames() const override { return static_cast<int>(frames_.size()); }
  double Timestamp(int frame) const override;
  PinholeCamera Camera() const override { return camera_; }
  bool HasDepth() const override { return has_depth_; }
  bool HasGroundTruth() const override { return has_gt_; }
  std::optional<Rigid3d> GroundTruthWorldFromCam(int frame) const override;
  // Throw if the file's size differs from the camera's.
  RgbImage ReadRgb(int frame) const override;
  DepthImage ReadDepth(int frame) const override;
  std::string FrameSource(int frame) const override;

 private:
  const FileFrame& At(int frame) const;

  std::string name_;
  PinholeCamera camera_;
  std::optional<PinholeCamera> rgb_camera_;
  double depth_scale_;
  std::vector<FileFrame> frames_;
  bool has_depth_ = false;
  bool has_gt_ = false;
};

}  // namespace magist3r
