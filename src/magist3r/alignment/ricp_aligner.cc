#include "magist3r/alignment/ricp_aligner.h"

#include <cmath>
#include <mutex>

#include <open3d/geometry/KDTreeSearchParam.h>
#include <open3d/geometry/PointCloud.h>
#include <open3d/pipelines/registration/CorrespondenceChecker.h>
#include <open3d/pipelines/registration/Feature.h>
#include <open3d/pipelines/registration/Registration.h>
#include <open3d/utility/Random.h>

#include "magist3r/geometry/rigid3d.h"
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

void IcpRefineOptions::Check() const {
  MAGIST3R_REQUIRE(voxel_relative > 0 && final_voxel_relative > 0 && final_voxel_relative <= voxel_relative,
                   "IcpRefineOptions: need 0 < final_voxel_relative <= voxel_relative, got ", final_voxel_relative,
                   " and ", voxel_relative);
  MAGIST3R_REQUIRE(distance_factor > 0, "IcpRefineOptions.distance_factor must be > 0, got ", distance_factor);
  MAGIST3R_REQUIRE(max_iterations >= 1, "IcpRefineOptions.max_iterations must be >= 1, got ", max_iterations);
  MAGIST3R_REQUIRE(min_correspondences >= 3, "IcpRefineOptions.min_correspondences must be >= 3, got ",
                   min_correspondences);
  MAGIST3R_REQUIRE(min_fitness >= 0 && min_fitness <= 1, "IcpRefineOptions.min_fitness must be in [0, 1], got ",
                   min_fitness);
  MAGIST3R_REQUIRE(max_rotation_deg > 0 && max_translation_relative > 0,
                   "IcpRefineOptions: the gates must be > 0");
  MAGIST3R_REQUIRE(information_effective_points >= 1,
                   "IcpRefineOptions.information_effective_points must be >= 1, got ", information_effective_points);
}

SubmapAlignment RefineAlignmentIcp(const Submap& target, const Submap& source, const Sim3d& initial,
                                   const IcpRefineOptions& options) {
  options.Check();
  SubmapAlignment result;
  result.target_from_source = initial;
  if (target.points.size() < 3 || source.points.size() < 3) {
    result.failure = "ICP refinement: a submap has fewer than 3 points";
    return result;
  }
  const double ref = target.median_depth > 0 ? target.median_depth : 1.0;
  const bool metric = target.metric_scale && source.metric_scale;
  // The source cloud in the target's frame under the initial estimate: ICP
  // estimates the rigid correction delta, target_from_source = delta * initial.
  auto tgt_all = ToOpen3d(target.points, 1.0);
  auto src_all = std::make_shared<open3d::geometry::PointCloud>();
  src_all->points_.reserve(source.points.size());
  for (const auto& p : source.points.points)
    if (p.allFinite()) src_all->points_.push_back(initial * p.cast<double>());
  Eigen::Matrix4d delta = Eigen::Matrix4d::Identity();
  reg::RegistrationResult fine;
  std::shared_ptr<open3d::geometry::PointCloud> src;
  for (double v = options.voxel_relative * ref;; v /= 2) {
    const double vv = std::max(v, options.final_voxel_relative * ref);
    auto tgt_v = tgt_all->VoxelDownSample(vv);
    src = src_all->VoxelDownSample(vv);
    if (tgt_v->points_.size() < 10 || src->points_.size() < 10) {
      result.failure = "ICP refinement: too few points after voxel downsampling";
      return result;
    }
    tgt_v->EstimateNormals(open3d::geometry::KDTreeSearchParamHybrid(3 * vv, 30));
    fine = reg::RegistrationICP(*src, *tgt_v, options.distance_factor * vv, delta,
                                reg::TransformationEstimationPointToPlane(),
                                reg::ICPConvergenceCriteria(1e-6, 1e-6, options.max_iterations));
    delta = fine.transformation_;
    if (vv <= options.final_voxel_relative * ref * 1.0001) break;
  }
  const int n = static_cast<int>(fine.correspondence_set_.size());
  const double fitness = static_cast<double>(n) / static_cast<double>(src->points_.size());
  result.num_correspondences = static_cast<int>(src->points_.size());
  result.num_inliers = n;
  result.rms = fine.inlier_rmse_;
  result.relative_rms = result.rms / ref;
  if (n < options.min_correspondences || fitness < options.min_fitness) {
    result.failure = StrCat("ICP refinement: ", n, " correspondences (", fitness,
                            " of the source), need ", options.min_correspondences, " and ", options.min_fitness);
    return result;
  }
  const Sim3d d = Sim3d::FromMatrix(Matrix3x4d(delta.topRows<3>()));
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  for (const auto& c : fine.correspondence_set_) centroid += src->points_[c[0]];
  centroid /= n;
  const double rotation = RotationAngle(d.rotation, Eigen::Quaterniond::Identity()) * 180 / M_PI;
  const double moved = (d * centroid - centroid).norm() / ref;
  if (rotation > options.max_rotation_deg || moved > options.max_translation_relative) {
    result.failure = StrCat("ICP refinement moved the estimate too far (", rotation, " deg, ", moved,
                            " of the median depth)");
    return result;
  }
  result.target_from_source = d * initial;
  const Sim3d source_from_target_initial = initial.Inverse();
  std::vector<Eigen::Vector3d> pts;
  std::vector<double> w;
  pts.reserve(n);
  for (const auto& c : fine.correspondence_set_) {
    pts.push_back(source_from_target_initial * src->points_[c[0]]);
    w.push_back(1.0);
  }
  result.information = PointAlignmentInformation(result.target_from_source, pts, w, std::max(result.rms, 1e-6 * ref),
                                                 options.information_effective_points, metric);
  result.success = true;
  return result;
}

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
