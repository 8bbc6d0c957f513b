#include "magist3r/alignment/ricp_aligner.h"

#include <cmath>
#include <mutex>

#include <open3d/geometry/KDTreeSearchParam.h>
#include <open3d/geometry/PointCloud.h>
#include <open3d/pipelines/registration/CorrespondenceChecker.h>
#include <open3d/pipelines/registration/Feature.h>
#include <open3d/pipelines/registration/Registration.h>
#include <open3d/utility/Random.h>

#include "magist3r/util/check.h"

namespace magist3r {
namespace {

namespace reg = open3d::pipelines::registration;

std::shared_ptr<open3d::geometry::PointCloud> ToOpen3d(const PointCloud& cloud, double scale) {
  auto pcd = std::make_shared<open3d::geometry::PointCloud>();
  pcd->points_.reserve(cloud.size());
  for (const auto& p : cloud.points)
    if (p.allFinite()) pcd->points_.push_back(scale * p.cast<double>());
  return pcd;
}

}  // namespace

RicpAligner::RicpAligner(const AlignerOptions& options) : options_(options) { options_.Check(); }

SubmapAlignment RicpAligner::Align(const Submap& target, const Submap& source) {
  SubmapAlignment result;
  if (target.points.size() < 3 || source.points.size() < 3) {
    result.failure = "a submap has fewer than 3 points";
    return result;
  }
  const double ref = target.median_depth > 0 ? target.median_depth : 1.0;
  const double pre_scale =
      (target.metric_scale && source.metric_scale) || !(source.median_depth > 0)
          ? 1.0
          : target.median_depth / source.median_depth;
  const double voxel = options_.ricp_voxel_relative * ref;

  auto tgt = ToOpen3d(target.points, 1.0)->VoxelDownSample(voxel);
  auto src = ToOpen3d(source.points, pre_scale)->VoxelDownSample(voxel);
  if (tgt->points_.size() < 10 || src->points_.size() < 10) {
    result.failure = "too few points after voxel downsampling";
    return result;
  }
  const open3d::geometry::KDTreeSearchParamHybrid normal_param(2 * voxel, 30);
  const open3d::geometry::KDTreeSearchParamHybrid feature_param(5 * voxel, 100);
  tgt->EstimateNormals(normal_param);
  src->EstimateNormals(normal_param);
  const auto tgt_f = reg::ComputeFPFHFeature(*tgt, feature_param);
  const auto src_f = reg::ComputeFPFHFeature(*src, feature_param);

  const bool metric = target.metric_scale && source.metric_scale;
  const double distance = 1.5 * voxel;
  reg::CorrespondenceCheckerBasedOnEdgeLength edge_check(0.9);
  reg::CorrespondenceCheckerBasedOnDistance dist_check(distance);
  reg::RegistrationResult global;
  {
    // Open3D's RANSAC draws from one process-wide generator: seeding it and
    // drawing happen under one lock, so that agents aligning in parallel
    // threads do not interleave their draws (each call starts from the seed).
    static std::mutex open3d_random;
    std::lock_guard<std::mutex> lock(open3d_random);
    open3d::utility::random::Seed(static_cast<int>(options_.seed));
    global = reg::RegistrationRANSACBasedOnFeatureMatching(
        *src, *tgt, *src_f, *tgt_f, /*mutual_filter=*/true, distance,
        reg::TransformationEstimationPointToPoint(!metric), 3, {edge_check, dist_check},
        reg::RANSACConvergenceCriteria(options_.ricp_max_iterations, options_.ricp_confidence));
  }
  if (global.correspondence_set_.size() < 3) {
    result.failure = "RANSAC on FPFH features found no consistent model";
    return result;
  }
  reg::RegistrationResult fine = reg::RegistrationICP(
      *src, *tgt, distance, global.transformation_,
      reg::TransformationEstimationPointToPoint(!metric), reg::ICPConvergenceCriteria(1e-6, 1e-6, 50));
  // Coarse to fine: ICP again at half the voxel each time, down to the
  // refinement voxel (features need a coarse voxel on large maps, accuracy
  // a fine one).
  const double refine_voxel = options_.ricp_refine_voxel_relative * ref;
  for (double v = voxel / 2; refine_voxel > 0 && v >= refine_voxel * 0.999; v /= 2) {
    auto tgt_v = ToOpen3d(target.points, 1.0)->VoxelDownSample(v);
    auto src_v = ToOpen3d(source.points, pre_scale)->VoxelDownSample(v);
    if (tgt_v->points_.size() < 10 || src_v->points_.size() < 10) break;
    fine = reg::RegistrationICP(*src_v, *tgt_v, 1.5 * v, fine.transformation_,
                                reg::TransformationEstimationPointToPoint(!metric),
                                reg::ICPConvergenceCriteria(1e-6, 1e-6, 50));
    tgt = tgt_v;
    src = src_v;
  }

  const Sim3d tgt_from_prescaled = Sim3d::FromMatrix(Matrix3x4d(fine.transformation_.topRows<3>()));
  const Sim3d prescale(pre_scale, Eigen::Quaterniond::Identity(), Eigen::Vector3d::Zero());
  result.target_from_source = tgt_from_prescaled * prescale;
  result.num_correspondences = static_cast<int>(src->points_.size());
  result.num_inliers = static_cast<int>(fine.correspondence_set_.size());
  result.rms = fine.inlier_rmse_;
  result.relative_rms = result.rms / ref;
  if (result.num_inliers < std::min<int>(options_.min_correspondences,
                                         static_cast<int>(src->points_.size()) / 4)) {
    result.failure = StrCat("too few ICP inliers (", result.num_inliers, ")");
    return result;
  }
  std::vector<Eigen::Vector3d> pts;
  std::vector<double> w;
  pts.reserve(fine.correspondence_set_.size());
  for (const auto& c : fine.correspondence_set_) {
    pts.push_back(src->points_[c[0]] / pre_scale);
    w.push_back(1.0);
  }
  result.information = PointAlignmentInformation(
      result.target_from_source, pts, w, std::max(result.rms, 1e-6 * ref),
      options_.information_effective_points, metric);
  result.success = true;
  return result;
}

}  // namespace magist3r
