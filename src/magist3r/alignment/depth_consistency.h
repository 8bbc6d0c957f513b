// The projective depth test, written once: is a 3D point, seen from a camera
// that has a depth map, where that depth map says a surface is, clearly in
// front of it (the camera would have looked through it: free space
// violated), or behind it / not comparable?
//
// Loop verification (loop/) uses it to compare two keyframes' depth maps;
// the map server's link validator (map/) uses it to test a proposed link
// against what the other side's keyframes saw.
#pragma once

#include <cstdint>

#include <Eigen/Core>

#include "magist3r/geometry/camera.h"
#include "magist3r/io/image.h"

namespace magist3r {

enum class DepthVerdict {
  kNotComparable,  // behind the camera, outside the image, or no valid depth there
  kAgree,          // within the tolerance of a valid depth around the pixel
  kViolate,        // clearly in front of every valid depth around the pixel
  kBehind,         // behind what the camera saw (occluded: says nothing)
};

// `p_cam`: the point in the camera's frame; `depth`: that camera's z-depth
// map with intrinsics `camera`. Agreement is |z / d - 1| <= tolerance with any
// valid depth d of the 3x3 neighbourhood of the pixel; a violation lies in
// front of all of them (z < d (1 - tolerance)), so that depth edges do not
// count against.
DepthVerdict CompareWithDepth(const Eigen::Vector3d& p_cam, const PinholeCamera& camera,
                              const DepthImage& depth, double tolerance);

struct DepthConsistency {
  std::int64_t agree = 0;
  std::int64_t violate = 0;
  void Add(DepthVerdict v) {
    if (v == DepthVerdict::kAgree) ++agree;
    if (v == DepthVerdict::kViolate) ++violate;
  }
  void Add(const DepthConsistency& o) {
    agree += o.agree;
    violate += o.violate;
  }
  std::int64_t Comparable() const { return agree + violate; }
  double AgreeRatio() const { return Comparable() > 0 ? static_cast<double>(agree) / Comparable() : 0.0; }
  double ViolationRatio() const {
    return Comparable() > 0 ? static_cast<double>(violate) / Comparable() : 0.0;
  }
};

}  // namespace magist3r
