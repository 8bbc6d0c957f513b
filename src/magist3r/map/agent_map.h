// One agent's map: its submaps, each submap's `world_from_submap` (Sim(3);
// the agent's world frame is its first submap's frame until the map server
// links it to the global world), the merge edges between submaps, and
// segments: when a merge fails, the next submap starts a new segment with a
// frame of its own instead of being chained through a bad transform.
#pragma once

#include <cstddef>
#include <string>
#include <vector>

#include "magist3r/alignment/submap_aligner.h"
#include "magist3r/frontend/submap.h"
#include "magist3r/geometry/sim3d.h"
#include "magist3r/io/trajectory.h"

namespace magist3r {

// A measured relation between two submaps (for the pose graph).
struct SubmapEdge {
  int target = 0;  // submap index
  int source = 0;
  Sim3d target_from_source;
  Eigen::Matrix<double, 7, 7> information = Eigen::Matrix<double, 7, 7>::Identity();
};

class AgentMap {
 public:
  explicit AgentMap(std::string agent) : agent_(std::move(agent)) {}

  const std::string& agent() const { return agent_; }
  int NumSubmaps() const { return static_cast<int>(submaps_.size()); }
  int NumSegments() const { return num_segments_; }

  // Appends a submap in `segment` (0..NumSegments(); NumSegments() opens a new one).
  int AddSubmap(Submap submap, const Sim3d& world_from_submap, int segment);
  void AddEdge(const SubmapEdge& edge) { edges_.push_back(edge); }

  const Submap& submap(int i) const { return submaps_.at(i); }
  Submap& mutable_submap(int i) { return submaps_.at(i); }
  const Sim3d& WorldFromSubmap(int i) const { return world_from_submap_.at(i); }
  void SetWorldFromSubmap(int i, const Sim3d& t) { world_from_submap_.at(i) = t; }
  int Segment(int i) const { return segment_.at(i); }
  const std::vector<SubmapEdge>& edges() const { return edges_; }

  // Every frame of the given submaps once (the first submap that holds it
  // gives its pose), in frame order, as world_from_cam.
  Trajectory TrajectoryOf(const std::vector<int>& submaps) const;
  // Frame indices of TrajectoryOf(submaps), same order.
  std::vector<int> FramesOf(const std::vector<int>& submaps) const;
  // Points of the given submaps in the world frame, downsampled with `voxel`
  // (world units; <= 0: no downsampling).
  PointCloud CloudOf(const std::vector<int>& submaps, double voxel) const;
  // The submaps of a segment, in order.
  std::vector<int> SegmentSubmaps(int segment) const;
  Trajectory SegmentTrajectory(int segment) const { return TrajectoryOf(SegmentSubmaps(segment)); }
  std::vector<int> SegmentFrames(int segment) const { return FramesOf(SegmentSubmaps(segment)); }
  PointCloud SegmentCloud(int segment, double voxel) const {
    return CloudOf(SegmentSubmaps(segment), voxel);
  }
  std::size_t MemoryBytes() const;

 private:
  std::string agent_;
  std::vector<Submap> submaps_;
  std::vector<Sim3d> world_from_submap_;
  std::vector<int> segment_;
  std::vector<SubmapEdge> edges_;
  int num_segments_ = 0;
};

}  // namespace magist3r
