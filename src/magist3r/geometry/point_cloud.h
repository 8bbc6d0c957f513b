// A coloured point cloud with per-point confidence (structure of arrays).
// colors and confidence are either empty or the same length as points.
#pragma once

#include <cstdint>
#include <vector>

#include <Eigen/Core>

namespace magist3r {

using Color3u8 = Eigen::Matrix<std::uint8_t, 3, 1>;

struct PointCloud {
  std::vector<Eigen::Vector3f> points;
  std::vector<Color3u8> colors;
  std::vector<float> confidence;

  std::size_t size() const { return points.size(); }
  bool empty() const { return points.empty(); }
  bool HasColors() const { return !colors.empty(); }
  bool HasConfidence() const { return !confidence.empty(); }
  void Reserve(std::size_t n) {
    points.reserve(n);
    colors.reserve(n);
    confidence.reserve(n);
  }
  // Appends other (colors/confidence are kept only if both clouds have them,
  // or this one is empty). An empty `other` changes nothing (it used to
  // clear the colours: one submap without points greyed the whole map).
  void Append(const PointCloud& other) {
    if (other.empty()) return;
    const bool was_empty = empty();
    points.insert(points.end(), other.points.begin(), other.points.end());
    if ((was_empty || HasColors()) && other.HasColors())
      colors.insert(colors.end(), other.colors.begin(), other.colors.end());
    else
      colors.clear();
    if ((was_empty || HasConfidence()) && other.HasConfidence())
      confidence.insert(confidence.end(), other.confidence.begin(), other.confidence.end());
    else
      confidence.clear();
  }
};

}  // namespace magist3r
