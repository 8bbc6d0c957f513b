// Merging submaps: strategies that estimate `target_from_source`, the Sim(3)
// (or SE(3) where both submaps are metric) that maps the source submap's frame
// into the target's, behind one interface. Chosen by name:
//   "overlap" closed form on the frames the two windows share (pixel-to-pixel
//             correspondences), refined by IRLS with a Huber kernel
//   "ricp"    RANSAC on FPFH features plus ICP on the submap clouds (Open3D),
//             the baseline the MAGiSt3R paper calls RICP
#pragma once

#include <memory>
#include <string>

#include <Eigen/Core>

#include "magist3r/frontend/submap.h"
#include "magist3r/geometry/sim3d.h"

namespace magist3r {

struct SubmapAlignment {
  bool success = false;
  std::string failure;  // why it failed (empty on success)
  Sim3d target_from_source;
  // Information (inverse covariance) of the estimate in the right-perturbation
  // tangent of geometry/lie.h: target_from_source * Exp(d), d = [rho, phi, sigma].
  Eigen::Matrix<double, 7, 7> information = Eigen::Matrix<double, 7, 7>::Zero();
  int num_correspondences = 0;
  int num_inliers = 0;
  // RMS residual, in target units: overlap, of the best rms_keep share of the
  // correspondences (a trimmed RMS); ricp, of the ICP inliers.
  double rms = 0;
  // Residual RMS divided by the target's median depth (scale-free quality).
  double relative_rms = 0;
};

struct AlignerOptions {
  // overlap: use every sample_stride-th pixel in x and y of the shared frames.
  int sample_stride = 2;
  // Huber threshold relative to the target's median depth (overlap) or the
  // target's voxel size times 3 (ricp).
  double huber_relative = 0.03;
  // Fewer correspondences (overlap) or inliers (ricp) than this is a failure.
  int min_correspondences = 200;
  // overlap: fewer inliers (residual under the Huber threshold) than this
  // fraction of the correspondences is a failure (--merge-min-inliers). 0.2
  // since 2026-12-25 (was 0.3): under the vggt-like source's correlated depth
  // biases two windows agree within 3 % of the depth on only 20-30 % of the
  // shared pixels in 11 of the 28 failed merges of the tuning split's
  // full-tier apartment (10 had less, 7 failed on the RMS), and each such
  // failure split an agent into segments that need loops of their own; the
  // agents' own-alignment ATE did not grow with them merged. Tuning split,
  // full tier (with the linker's clique consensus): apartment coverage 90.1
  // -> 93.0 %, office 99.7 -> 99.9 % at the same joint ATE
  // (docs/benchmarks.md, "Links checked where their whole clique puts them").
  double min_inlier_ratio = 0.2;
  // A result whose relative RMS exceeds this is a failure.
  double max_relative_rms = 0.1;
  // overlap: the RMS is over this share of the correspondences with the
  // smallest residuals (1 = all). A point map's few gross depth outliers
  // (1-2 % of the pixels, 10-100 % off) otherwise decide the RMS alone.
  double rms_keep = 0.9;
  // Cap on the number of correspondences that count as independent when the
  // information matrix is formed (pixels of one depth map are correlated).
  int information_effective_points = 500;
  // ricp: voxel size relative to the submap's median depth for features.
  double ricp_voxel_relative = 0.03;
  // ricp: after ICP at the feature voxel, ICP again at half the voxel each
  // time down to this one (relative to the median depth; 0 = no refinement).
  double ricp_refine_voxel_relative = 0;
  int ricp_max_iterations = 100000;
  double ricp_confidence = 0.999;
  std::uint64_t seed = 0;

  void Check() const;
};

class SubmapAligner {
 public:
  virtual ~SubmapAligner() = default;
  virtual std::string name() const = 0;
  // Estimates target_from_source. Failures are results, not exceptions.
  virtual SubmapAlignment Align(const Submap& target, const Submap& source) = 0;
};

// Throws magist3r::Error naming the option if `name` is unknown.
std::unique_ptr<SubmapAligner> CreateSubmapAligner(const std::string& name,
                                                   const AlignerOptions& options);

// Information of a Sim(3)/SE(3) point alignment: sum_i w_i J_i^T J_i / sigma^2
// rescaled so that the total weight counts as min(n, effective_points)
// points, with J_i the Jacobian of target_from_source * Exp(d) * src_i.
// `metric` zeroes the scale row/column and gives the scale a large information.
Eigen::Matrix<double, 7, 7> PointAlignmentInformation(const Sim3d& target_from_source,
                                                      const std::vector<Eigen::Vector3d>& src,
                                                      const std::vector<double>& weights,
                                                      double sigma, int effective_points,
                                                      bool metric);

}  // namespace magist3r
