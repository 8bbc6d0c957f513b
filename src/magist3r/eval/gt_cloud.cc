#include "magist3r/eval/gt_cloud.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <unordered_map>

#include "magist3r/util/check.h"
#include "magist3r/util/logging.h"

namespace magist3r {

void GroundTruthCloudOptions::Check() const {
  MAGIST3R_REQUIRE(frame_stride >= 1, "--gt-frame-stride must be >= 1, got ",
                   frame_stride);
  MAGIST3R_REQUIRE(pixel_stride >= 1, "--gt-pixel-stride must be >= 1, got ",
                   pixel_stride);
  MAGIST3R_REQUIRE(std::isfinite(max_depth) && max_depth >= 0,
                   "--gt-max-depth must be >= 0, got ", max_depth);
  MAGIST3R_REQUIRE(std::isfinite(voxel_size) && voxel_size > 0,
                   "--gt-voxel must be positive, got ", voxel_size);
}

struct VoxelCentroids::Impl {
  double inv_voxel;
  struct Acc {
    Eigen::Vector3d sum = Eigen::Vector3d::Zero();
    int count = 0;
  };
  std::unordered_map<std::uint64_t, Acc> voxels;

  std::uint64_t Key(const Eigen::Vector3d& p) const {
    auto q = [&](double v) {
      const double f = std::floor(v * inv_voxel) + (1 << 20);
      return static_cast<std::uint64_t>(std::clamp(f, 0.0, double((1 << 21) - 1)));
    };
    return (q(p.x()) << 42) | (q(p.y()) << 21) | q(p.z());
  }
};

VoxelCentroids::VoxelCentroids(double voxel_size) : impl_(std::make_unique<Impl>()) {
  MAGIST3R_REQUIRE(std::isfinite(voxel_size) && voxel_size > 0,
                   "voxel size must be positive, got ", voxel_size);
  impl_->inv_voxel = 1.0 / voxel_size;
}

VoxelCentroids::~VoxelCentroids() = default;

void VoxelCentroids::Add(const Eigen::Vector3d& p) {
  if (!p.allFinite()) return;
  Impl::Acc& a = impl_->voxels[impl_->Key(p)];
  a.sum += p;
  a.count++;
}

std::size_t VoxelCentroids::size() const { return impl_->voxels.size(); }

std::vector<Eigen::Vector3f> VoxelCentroids::Centroids() const {
  std::vector<std::pair<std::uint64_t, const Impl::Acc*>> sorted;
  sorted.reserve(impl_->voxels.size());
  for (const auto& [k, a] : impl_->voxels) sorted.emplace_back(k, &a);
  std::sort(sorted.begin(), sorted.end(),
            [](const auto& a, const auto& b) { return a.first < b.first; });
  std::vector<Eigen::Vector3f> out;
  out.reserve(sorted.size());
  for (const auto& [k, a] : sorted) out.push_back((a->sum / a->count).cast<float>());
  return out;
}

std::vector<Eigen::Vector3f> BuildGroundTruthCloud(const Dataset& dataset,
                                                   const GroundTruthCloudOptions& options) {
  options.Check();
  VoxelCentroids voxels(options.voxel_size);
  int used_agents = 0;
  std::size_t raw_points = 0;
  int skipped_frames = 0;
  std::string first_skipped;
  for (const auto& agent : dataset.agents) {
    if (!options.agents.empty() &&
        std::find(options.agents.begin(), options.agents.end(), agent->name()) == options.agents.end())
      continue;
    if (!agent->HasDepth() || !agent->HasGroundTruth()) {
      MAGIST3R_LOG(WARNING) << dataset.root << ": agent '" << agent->name()
                            << "' has no depth or no ground-truth poses; not in the GT cloud";
      continue;
    }
    ++used_agents;
    const PinholeCamera cam = agent->Camera();
    for (int f = 0; f < agent->NumFrames(); f += options.frame_stride) {
      const std::optional<Rigid3d> pose = agent->GroundTruthWorldFromCam(f);
      if (!pose) continue;
      // A depth map that cannot be read is skipped and counted, as the run
      // skips the frame: the same file is treated the same way everywhere.
      DepthImage depth;
      try {
        depth = agent->ReadDepth(f);
        MAGIST3R_REQUIRE(depth.width == cam.width && depth.height == cam.height,
                         agent->FrameSource(f), ": depth is ", depth.width, "x", depth.height,
                         " but the camera is ", cam.width, "x", cam.height);
      } catch (const Error& e) {
        if (skipped_frames++ == 0) first_skipped = e.what();
        continue;
      }
      const Eigen::Matrix3d R = pose->RotationMatrix();
      for (int y = 0; y < depth.height; y += options.pixel_stride) {
        for (int x = 0; x < depth.width; x += options.pixel_stride) {
          const double z = depth.at(x, y);
          if (!(z > 0) || !std::isfinite(z)) continue;
          if (options.max_depth > 0 && z > options.max_depth) continue;
          const Eigen::Vector3d p_cam = cam.Unproject(Eigen::Vector2d(x, y), z);
          voxels.Add(R * p_cam + pose->translation);
          ++raw_points;
        }
      }
    }
  }
  if (skipped_frames > 0) {
    MAGIST3R_LOG(WARNING) << "ground-truth cloud: " << skipped_frames
                          << " depth map(s) could not be read and were skipped (first: "
                          << first_skipped << ")";
  }
  MAGIST3R_REQUIRE(used_agents > 0, dataset.root,
                   ": no agent has both depth and ground-truth poses, so no ground-truth cloud "
                   "can be built");
  MAGIST3R_REQUIRE(voxels.size() > 0, dataset.root,
                   ": the ground-truth depth maps hold no valid depth",
                   skipped_frames > 0 ? StrCat(" (", skipped_frames, " could not be read; first: ",
                                               first_skipped, ")")
                                      : std::string());
  MAGIST3R_LOG(INFO) << "ground-truth cloud: " << raw_points << " points from " << used_agents
                     << " agent(s), " << voxels.size() << " after " << options.voxel_size
                     << " m voxels";
  return voxels.Centroids();
}

}  // namespace magist3r
