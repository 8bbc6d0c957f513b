// A 2D occupancy grid of the walkable floor with the clearance (distance to the
// nearest wall or obstacle) of every cell. Used to place furniture without
// cutting rooms apart, to plan agent paths and to check them for collisions.
#pragma once

#include <cstdint>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace magist3r::synthetic {

struct Scene;

class FloorGrid {
 public:
  FloorGrid() = default;
  // A grid over `bounds` (plus a one-cell blocked border) with square cells of
  // `cell` metres; every cell starts blocked.
  FloorGrid(const Eigen::AlignedBox2d& bounds, double cell);

  void MarkFree(const Eigen::AlignedBox2d& box);
  // Blocks every cell whose centre lies in `box` grown by `inflate` metres.
  void MarkBlocked(const Eigen::AlignedBox2d& box, double inflate = 0.0);
  // Computes the clearance of every cell (Euclidean distance from its centre to
  // the nearest blocked cell centre, in metres). Call after the Mark* calls.
  void ComputeClearance();

  bool InGrid(const Eigen::Vector2i& c) const {
    return c.x() >= 0 && c.y() >= 0 && c.x() < width_ && c.y() < height_;
  }
  Eigen::Vector2i CellOf(const Eigen::Vector2d& xy) const;
  Eigen::Vector2d CellCenter(const Eigen::Vector2i& c) const;
  bool IsFree(const Eigen::Vector2i& c) const { return InGrid(c) && free_[Index(c)] != 0; }
  // Clearance in metres (0 for blocked or outside cells). Needs ComputeClearance().
  double Clearance(const Eigen::Vector2i& c) const {
    return InGrid(c) ? clearance_[Index(c)] : 0.0;
  }
  double ClearanceAt(const Eigen::Vector2d& xy) const { return Clearance(CellOf(xy)); }

  int width() const { return width_; }
  int height() const { return height_; }
  double cell() const { return cell_; }
  std::size_t Index(const Eigen::Vector2i& c) const {
    return static_cast<std::size_t>(c.y()) * width_ + c.x();
  }

 private:
  Eigen::Vector2d origin_ = Eigen::Vector2d::Zero();  // corner of cell (0, 0)
  double cell_ = 0.05;
  int width_ = 0, height_ = 0;
  std::vector<std::uint8_t> free_;
  std::vector<float> clearance_;
};

// The walkable floor of a scene: region floors and door passages are free,
// walls (the gaps between regions) and furniture footprints are blocked.
FloorGrid BuildFloorGrid(const Scene& scene, double cell = 0.05);

}  // namespace magist3r::synthetic
