// Project Aria's fisheye camera model "Fisheye624" (projectaria_tools'
// FisheyeRadTanThinPrism with 6 radial, 2 tangential and 4 thin-prism
// coefficients and one focal length), ported from its documented equations:
//
//   a = x / z, b = y / z, r = sqrt(a^2 + b^2), th = atan(r)
//   [x_r, y_r] = th (1 + k0 th^2 + k1 th^4 + ... + k5 th^12) / r * [a, b]
//   rd^2 = x_r^2 + y_r^2
//   uv = [x_r, y_r]
//      + 2 ([x_r, y_r] . p) [x_r, y_r] + rd^2 p                  (tangential)
//      + [s0 rd^2 + s1 rd^4, s2 rd^2 + s3 rd^4]                 (thin prism)
//   pixel = f uv + [cx, cy]
//
// Parameters in projectaria_tools' order: f, cx, cy, k0..k5, p0, p1, s0..s3.
// Pixel centres at integer coordinates (as PinholeCamera). Used to rectify
// the Aria Synthetic Environments images (io/dataset_formats.h, "ase").
#pragma once

#include <array>

#include <Eigen/Core>

namespace magist3r {

struct Fisheye624 {
  double f = 0, cx = 0, cy = 0;
  std::array<double, 6> k{};
  std::array<double, 2> p{};
  std::array<double, 4> s{};

  // The 15 parameters in projectaria_tools' order.
  static Fisheye624 FromParams(const std::array<double, 15>& params);
  // Camera point (z > 0) to pixel.
  Eigen::Vector2d Project(const Eigen::Vector3d& p_cam) const;
  // Pixel to a camera ray (z = 1), by Newton's method on the distortion and
  // on the theta polynomial (as the reference does); for tests and writers.
  Eigen::Vector3d Unproject(const Eigen::Vector2d& uv) const;
  // The same model for an image scaled by `scale` (pixel centres rescaled:
  // c' = scale (c + 0.5) - 0.5).
  Fisheye624 Scaled(double scale) const;
};

}  // namespace magist3r
