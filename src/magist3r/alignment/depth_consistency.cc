#include "magist3r/alignment/depth_consistency.h"

#include <algorithm>
#include <cmath>

namespace magist3r {

DepthVerdict CompareWithDepth(const Eigen::Vector3d& p_cam, const PinholeCamera& camera,
                              const DepthImage& depth, double tolerance) {
  if (!(p_cam.z() > 0) || depth.empty()) return DepthVerdict::kNotComparable;
  const Eigen::Vector2d uv = camera.Project(p_cam);
  if (!camera.InImage(uv)) return DepthVerdict::kNotComparable;
  const int x = static_cast<int>(std::lround(uv.x())), y = static_cast<int>(std::lround(uv.y()));
  if (x < 0 || y < 0 || x >= depth.width || y >= depth.height) return DepthVerdict::kNotComparable;
  bool any = false, agree = false, in_front_of_all = true;
  for (int yy = std::max(0, y - 1); yy <= std::min(depth.height - 1, y + 1); ++yy)
    for (int xx = std::max(0, x - 1); xx <= std::min(depth.width - 1, x + 1); ++xx) {
      const float d = depth.at(xx, yy);
      if (!(d > 0) || !std::isfinite(d)) continue;
      any = true;
      const double r = p_cam.z() / d;
      if (std::abs(r - 1.0) <= tolerance) agree = true;
      if (r >= 1.0 - tolerance) in_front_of_all = false;
    }
  if (!any) return DepthVerdict::kNotComparable;
  if (agree) return DepthVerdict::kAgree;
  return in_front_of_all ? DepthVerdict::kViolate : DepthVerdict::kBehind;
}

}  // namespace magist3r
