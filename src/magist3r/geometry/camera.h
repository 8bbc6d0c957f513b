// Pinhole camera without distortion.
//
// Pixel convention (OpenCV, and the Replica/TUM intrinsics): pixel (u, v) is
// column u, row v, and integer coordinates are pixel *centres*: the centre of
// the top-left pixel is (0, 0), the image spans [-0.5, width-0.5] x
// [-0.5, height-0.5]. So an ideal centred camera has cx = (width-1)/2, e.g.
// Replica 1200x680 has cx=599.5, cy=339.5. Camera axes: x right, y down,
// z forward (OpenCV).
#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>

namespace magist3r {

struct PinholeCamera {
  double fx = 0, fy = 0, cx = 0, cy = 0;
  int width = 0, height = 0;

  PinholeCamera() = default;
  PinholeCamera(double fx_, double fy_, double cx_, double cy_, int w, int h)
      : fx(fx_), fy(fy_), cx(cx_), cy(cy_), width(w), height(h) {}

  // A camera with the principal point at the image centre and the given
  // horizontal field of view (radians).
  static PinholeCamera FromFov(int width, int height, double hfov_rad);

  // Throws magist3r::Error naming `what` if the parameters are not usable
  // (non-positive focal length or size, non-finite values).
  void Check(const std::string& what = "camera") const;

  Eigen::Matrix3d K() const;
  static PinholeCamera FromK(const Eigen::Matrix3d& K, int width, int height);

  // Camera point (z > 0) to pixel. Undefined for z <= 0.
  Eigen::Vector2d Project(const Eigen::Vector3d& p_cam) const {
    return {fx * p_cam.x() / p_cam.z() + cx, fy * p_cam.y() / p_cam.z() + cy};
  }
  // Pixel and z-depth (along the optical axis) to camera point.
  Eigen::Vector3d Unproject(const Eigen::Vector2d& uv, double depth) const {
    return {(uv.x() - cx) / fx * depth, (uv.y() - cy) / fy * depth, depth};
  }
  // Unit-z ray direction through a pixel: (x/z, y/z, 1).
  Eigen::Vector3d Ray(const Eigen::Vector2d& uv) const { return Unproject(uv, 1.0); }
  bool InImage(const Eigen::Vector2d& uv) const {
    return uv.x() >= -0.5 && uv.y() >= -0.5 && uv.x() < width - 0.5 && uv.y() < height - 0.5;
  }

  // The same camera for an image resized to (w, h) (pixel centres rescaled).
  PinholeCamera Scaled(int w, int h) const;
};

// A z-depth map (row-major, height*width, metres; <=0 or non-finite = invalid)
// to a point map in the camera frame (row-major, one point per pixel; invalid
// pixels give NaN points).
std::vector<Eigen::Vector3f> DepthToPointMap(const PinholeCamera& camera, const float* depth);

}  // namespace magist3r
