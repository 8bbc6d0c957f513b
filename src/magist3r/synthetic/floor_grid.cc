#include "magist3r/synthetic/floor_grid.h"

#include <algorithm>
#include <cmath>

#include <opencv2/imgproc.hpp>

#include "magist3r/synthetic/scene.h"
#include "magist3r/util/check.h"

namespace magist3r::synthetic {

FloorGrid::FloorGrid(const Eigen::AlignedBox2d& bounds, double cell) : cell_(cell) {
  MAGIST3R_CHECK(cell > 0 && !bounds.isEmpty());
  origin_ = bounds.min() - Eigen::Vector2d::Constant(cell);
  const Eigen::Vector2d size = bounds.sizes();
  width_ = static_cast<int>(std::ceil(size.x() / cell)) + 2;
  height_ = static_cast<int>(std::ceil(size.y() / cell)) + 2;
  free_.assign(static_cast<std::size_t>(width_) * height_, 0);
  clearance_.assign(free_.size(), 0.0f);
}

Eigen::Vector2i FloorGrid::CellOf(const Eigen::Vector2d& xy) const {
  const Eigen::Vector2d g = (xy - origin_) / cell_;
  return {static_cast<int>(std::floor(g.x())), static_cast<int>(std::floor(g.y()))};
}

Eigen::Vector2d FloorGrid::CellCenter(const Eigen::Vector2i& c) const {
  return origin_ + (c.cast<double>() + Eigen::Vector2d::Constant(0.5)) * cell_;
}

namespace {
// Cells whose centres lie inside `box`: [lo, hi) index ranges.
void CellRange(const Eigen::AlignedBox2d& box, const Eigen::Vector2d& origin, double cell, int w,
               int h, Eigen::Vector2i* lo, Eigen::Vector2i* hi) {
  for (int k = 0; k < 2; ++k) {
    const int n = k == 0 ? w : h;
    // centre (i + 0.5) * cell + origin in [min, max]
    const int a = static_cast<int>(std::ceil((box.min()[k] - origin[k]) / cell - 0.5));
    const int b = static_cast<int>(std::floor((box.max()[k] - origin[k]) / cell - 0.5)) + 1;
    (*lo)[k] = std::clamp(a, 0, n);
    (*hi)[k] = std::clamp(b, 0, n);
  }
}
}  // namespace

void FloorGrid::MarkFree(const Eigen::AlignedBox2d& box) {
  Eigen::Vector2i lo, hi;
  CellRange(box, origin_, cell_, width_, height_, &lo, &hi);
  // Keep the one-cell border blocked.
  for (int y = std::max(lo.y(), 1); y < std::min(hi.y(), height_ - 1); ++y)
    for (int x = std::max(lo.x(), 1); x < std::min(hi.x(), width_ - 1); ++x)
      free_[static_cast<std::size_t>(y) * width_ + x] = 1;
}

void FloorGrid::MarkBlocked(const Eigen::AlignedBox2d& box, double inflate) {
  Eigen::AlignedBox2d grown(box.min() - Eigen::Vector2d::Constant(inflate),
                            box.max() + Eigen::Vector2d::Constant(inflate));
  Eigen::Vector2i lo, hi;
  CellRange(grown, origin_, cell_, width_, height_, &lo, &hi);
  for (int y = lo.y(); y < hi.y(); ++y)
    for (int x = lo.x(); x < hi.x(); ++x) free_[static_cast<std::size_t>(y) * width_ + x] = 0;
}

void FloorGrid::ComputeClearance() {
  cv::Mat mask(height_, width_, CV_8U, free_.data());
  cv::Mat dist;
  cv::distanceTransform(mask, dist, cv::DIST_L2, cv::DIST_MASK_PRECISE, CV_32F);
  for (int y = 0; y < height_; ++y) {
    const float* row = dist.ptr<float>(y);
    for (int x = 0; x < width_; ++x)
      clearance_[static_cast<std::size_t>(y) * width_ + x] =
          static_cast<float>(row[x] * cell_);
  }
}

FloorGrid BuildFloorGrid(const Scene& scene, double cell) {
  Eigen::AlignedBox2d bounds;
  for (const Region& r : scene.regions) bounds.extend(r.box);
  for (const Door& d : scene.doors) bounds.extend(d.passage);
  FloorGrid grid(bounds, cell);
  for (const Region& r : scene.regions) grid.MarkFree(r.box);
  for (const Door& d : scene.doors) grid.MarkFree(d.passage);
  for (const Obstacle& o : scene.obstacles) grid.MarkBlocked(o.footprint);
  grid.ComputeClearance();
  return grid;
}

}  // namespace magist3r::synthetic
