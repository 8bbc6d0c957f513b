#include "magist3r/geometry/camera.h"

#include <cmath>
#include <limits>

#include "magist3r/util/check.h"

namespace magist3r {

PinholeCamera PinholeCamera::FromFov(int width, int height, double hfov_rad) {
  const double f = 0.5 * width / std::tan(0.5 * hfov_rad);
  return PinholeCamera(f, f, 0.5 * (width - 1), 0.5 * (height - 1), width, height);
}

void PinholeCamera::Check(const std::string& what) const {
  MAGIST3R_REQUIRE(width > 0 && height > 0, what, ": image size must be positive, got ", width,
                   "x", height);
  MAGIST3R_REQUIRE(std::isfinite(fx) && std::isfinite(fy) && fx > 0 && fy > 0, what,
                   ": focal lengths must be positive and finite, got fx=", fx, " fy=", fy);
  MAGIST3R_REQUIRE(std::isfinite(cx) && std::isfinite(cy), what,
                   ": principal point must be finite, got cx=", cx, " cy=", cy);
}

Eigen::Matrix3d PinholeCamera::K() const {
  Eigen::Matrix3d K;
  K << fx, 0, cx, 0, fy, cy, 0, 0, 1;
  return K;
}

PinholeCamera PinholeCamera::FromK(const Eigen::Matrix3d& K, int width, int height) {
  return PinholeCamera(K(0, 0), K(1, 1), K(0, 2), K(1, 2), width, height);
}

PinholeCamera PinholeCamera::Scaled(int w, int h) const {
  const double sx = static_cast<double>(w) / width;
  const double sy = static_cast<double>(h) / height;
  // Pixel centres: u' + 0.5 = (u + 0.5) * sx.
  return PinholeCamera(fx * sx, fy * sy, (cx + 0.5) * sx - 0.5, (cy + 0.5) * sy - 0.5, w, h);
}

std::vector<Eigen::Vector3f> DepthToPointMap(const PinholeCamera& camera, const float* depth) {
  const float nan = std::numeric_limits<float>::quiet_NaN();
  std::vector<Eigen::Vector3f> out(static_cast<std::size_t>(camera.width) * camera.height);
  for (int v = 0; v < camera.height; ++v) {
    for (int u = 0; u < camera.width; ++u) {
      const std::size_t i = static_cast<std::size_t>(v) * camera.width + u;
      const float d = depth[i];
      if (!(d > 0) || !std::isfinite(d)) {
        out[i] = Eigen::Vector3f(nan, nan, nan);
        continue;
      }
      out[i] = camera.Unproject(Eigen::Vector2d(u, v), d).cast<float>();
    }
  }
  return out;
}

}  // namespace magist3r
