#include "magist3r/io/file_sequence.h"

#include <algorithm>

#include "magist3r/io/image_io.h"
#include "magist3r/util/check.h"

namespace magist3r {

FileSequence::FileSequence(std::string name, PinholeCamera camera, double depth_scale,
                           std::vector<FileFrame> frames)
    : name_(std::move(name)),
      camera_(camera),
      depth_scale_(depth_scale),
      frames_(std::move(frames)) {
  MAGIST3R_CHECK(!frames_.empty(), "FileSequence ", name_, " without frames");
  has_depth_ = std::all_of(frames_.begin(), frames_.end(),
                           [](const FileFrame& f) { return !f.depth_path.empty(); });
  has_gt_ = std::any_of(frames_.begin(), frames_.end(),
                        [](const FileFrame& f) { return f.world_from_cam.has_value(); });
}

const FileFrame& FileSequence::At(int frame) const {
  MAGIST3R_REQUIRE(frame >= 0 && frame < NumFrames(), "agent '", name_, "': frame ", frame,
                   " is out of range (", NumFrames(), " frames)");
  return frames_[frame];
}

double FileSequence::Timestamp(int frame) const { return At(frame).timestamp; }

std::optional<Rigid3d> FileSequence::GroundTruthWorldFromCam(int frame) const {
  return At(frame).world_from_cam;
}

RgbImage FileSequence::ReadRgb(int frame) const {
  const FileFrame& f = At(frame);
  RgbImage image = ReadRgbImage(f.rgb_path);
  if (rgb_camera_) {
    MAGIST3R_REQUIRE(image.width == rgb_camera_->width && image.height == rgb_camera_->height, f.rgb_path,
                     ": image is ", image.width, "x", image.height, " but the colour camera of agent '", name_,
                     "' is ", rgb_camera_->width, "x", rgb_camera_->height);
    return ResampleIntoCamera(image, *rgb_camera_, camera_);
  }
  MAGIST3R_REQUIRE(image.width == camera_.width && image.height == camera_.height, f.rgb_path,
                   ": image is ", image.width, "x", image.height, " but the camera of agent '",
                   name_, "' is ", camera_.width, "x", camera_.height);
  return image;
}

DepthImage FileSequence::ReadDepth(int frame) const {
  const FileFrame& f = At(frame);
  MAGIST3R_REQUIRE(has_depth_, "agent '", name_, "' has no depth (", f.rgb_path, ")");
  DepthImage depth = ReadDepthPng(f.depth_path, depth_scale_);
  MAGIST3R_REQUIRE(depth.width == camera_.width && depth.height == camera_.height, f.depth_path,
                   ": depth is ", depth.width, "x", depth.height, " but the camera of agent '",
                   name_, "' is ", camera_.width, "x", camera_.height);
  return depth;
}

std::string FileSequence::FrameSource(int frame) const { return At(frame).rgb_path; }

}  // namespace magist3r
