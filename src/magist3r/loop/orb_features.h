// ORB features of a keyframe, lifted to 3D through its point map: what place
// recognition (bag of words) and geometric verification need, in a form that
// travels in a message (no OpenCV types in this header).
#pragma once

#include <array>
#include <bit>
#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "magist3r/frontend/submap.h"
#include "magist3r/geometry/camera.h"
#include "magist3r/geometry/rigid3d.h"
#include "magist3r/io/image.h"

namespace magist3r {

// A 256-bit ORB descriptor (OpenCV's byte order, packed into 4 words).
using OrbDescriptor = std::array<std::uint64_t, 4>;

inline int HammingDistance(const OrbDescriptor& a, const OrbDescriptor& b) {
  return std::popcount(a[0] ^ b[0]) + std::popcount(a[1] ^ b[1]) + std::popcount(a[2] ^ b[2]) +
         std::popcount(a[3] ^ b[3]);
}

struct OrbOptions {
  // Features kept per image (OpenCV ORB nfeatures).
  int max_features = 1000;
  // Pyramid scale factor (> 1) and number of levels (>= 1).
  double scale_factor = 1.2;
  int num_levels = 8;
  // FAST threshold; synthetic and indoor images have low contrast, so lower
  // than OpenCV's default of 20.
  int fast_threshold = 10;
  // Border (pixels) without features; also ORB's patch size.
  int edge_threshold = 19;
  // The coarse depth map kept for dense consistency checks is the keyframe's
  // depth subsampled to about this width (pixels).
  int coarse_depth_width = 64;
  // Views per submap whose features are extracted (--loop-views): the
  // keyframe and up to views - 1 other frames that keep dense data when the
  // submap enters its agent's map (the frames it shares with the previous and
  // the next window, farthest from the keyframe first). Loop verification
  // then tries every pair of views of the two submaps, so that two submaps
  // that saw the same place from different ends of their windows still
  // match. 1: the keyframe alone.
  int views = 1;

  // Throws magist3r::Error naming the bad field.
  void Check() const;
};

struct OrbFeatures {
  std::vector<Eigen::Vector2f> keypoints;  // pixel coordinates (OpenCV convention)
  std::vector<float> sizes;                // keypoint diameter, pixels
  std::vector<OrbDescriptor> descriptors;  // one per keypoint
};

// ORB on an RGB image (converted to grey). Deterministic.
OrbFeatures ExtractOrb(const RgbImage& image, const OrbOptions& options);

// A keyframe's features in its submap's frame.
struct KeyframeFeatures {
  PinholeCamera camera;      // the keyframe's camera (source resolution)
  Rigid3d submap_from_cam;   // the keyframe's pose in its submap
  OrbFeatures orb;
  // Per keypoint: the point map at the keypoint's pixel, in the submap frame;
  // NaN where the pixel is invalid or under the submap's confidence threshold.
  std::vector<Eigen::Vector3f> points;
  // Median valid depth of the keyframe, submap units (> 0 when any is valid).
  double median_depth = 0;
  // Subsampled z-depth of the keyframe (submap units, 0 = invalid or not
  // confident) and the camera at that resolution, for the dense check.
  DepthImage coarse_depth;
  PinholeCamera coarse_camera;
  bool metric_scale = false;
  // The submap's other views (OrbOptions::views), each in the same submap
  // frame and with no other views of its own. Empty: the keyframe alone.
  std::vector<KeyframeFeatures> other_views;

  int NumViews() const { return 1 + static_cast<int>(other_views.size()); }
  // View 0 is this keyframe, view i > 0 other_views[i - 1].
  const KeyframeFeatures& View(int i) const { return i == 0 ? *this : other_views.at(i - 1); }
  int NumValidPoints() const;
};

// Extracts ORB from the keyframe's RGB and lifts it through the keyframe's
// point map, and the same for up to options.views - 1 other frames with
// dense data and RGB. Throws magist3r::Error if the submap has no dense
// keyframe.
KeyframeFeatures ExtractKeyframeFeatures(const Submap& submap, const OrbOptions& options);

}  // namespace magist3r
