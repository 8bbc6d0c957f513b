#include "magist3r/map/agent_map.h"

#include <map>

#include "magist3r/geometry/voxel_grid.h"
#include "magist3r/util/check.h"

namespace magist3r {

int AgentMap::AddSubmap(Submap submap, const Sim3d& world_from_submap, int segment) {
  MAGIST3R_CHECK(segment >= 0 && segment <= num_segments_, "segment ", segment);
  if (segment == num_segments_) ++num_segments_;
  submaps_.push_back(std::move(submap));
  world_from_submap_.push_back(world_from_submap);
  segment_.push_back(segment);
  return static_cast<int>(submaps_.size()) - 1;
}

namespace {
template <typename Fn>
void ForEachFirstFrame(const std::vector<Submap>& submaps, const std::vector<int>& which, Fn fn) {
  std::map<int, std::pair<int, int>> first;  // frame -> (submap, frame slot)
  for (int s : which) {
    for (std::size_t f = 0; f < submaps[s].frames.size(); ++f)
      first.emplace(submaps[s].frames[f].frame, std::make_pair(s, static_cast<int>(f)));
  }
  for (const auto& [frame, where] : first) fn(frame, where.first, where.second);
}
}  // namespace

std::vector<int> AgentMap::SegmentSubmaps(int segment) const {
  std::vector<int> out;
  for (std::size_t s = 0; s < submaps_.size(); ++s)
    if (segment_[s] == segment) out.push_back(static_cast<int>(s));
  return out;
}

Trajectory AgentMap::TrajectoryOf(const std::vector<int>& submaps) const {
  Trajectory t;
  ForEachFirstFrame(submaps_, submaps, [&](int, int s, int f) {
    const SubmapFrame& sf = submaps_[s].frames[f];
    t.push_back({sf.timestamp, world_from_submap_[s].TransformPose(sf.submap_from_cam)});
  });
  return t;
}

std::vector<int> AgentMap::FramesOf(const std::vector<int>& submaps) const {
  std::vector<int> frames;
  ForEachFirstFrame(submaps_, submaps, [&](int frame, int, int) { frames.push_back(frame); });
  return frames;
}

PointCloud AgentMap::CloudOf(const std::vector<int>& submaps, double voxel) const {
  PointCloud all;
  for (int s : submaps) {
    PointCloud moved = submaps_[s].points;
    const Sim3d& T = world_from_submap_[s];
    for (auto& p : moved.points) p = (T * p.cast<double>()).cast<float>();
    all.Append(moved);
  }
  if (voxel > 0 && !all.empty()) return VoxelDownsample(all, voxel);
  return all;
}

std::size_t AgentMap::MemoryBytes() const {
  std::size_t bytes = sizeof(AgentMap);
  for (const Submap& s : submaps_) bytes += s.MemoryBytes();
  bytes += edges_.size() * sizeof(SubmapEdge);
  return bytes;
}

}  // namespace magist3r
