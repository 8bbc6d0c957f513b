#include "magist3r/alignment/submap_aligner.h"

#include <cmath>

#include "magist3r/alignment/overlap_aligner.h"
#include "magist3r/alignment/ricp_aligner.h"
#include "magist3r/geometry/lie.h"
#include "magist3r/util/check.h"

namespace magist3r {

void AlignerOptions::Check() const {
  MAGIST3R_REQUIRE(sample_stride >= 1, "aligner option sample_stride must be >= 1, got ",
                   sample_stride);
  MAGIST3R_REQUIRE(huber_relative > 0, "aligner option huber_relative must be > 0, got ",
                   huber_relative);
  MAGIST3R_REQUIRE(min_correspondences >= 3,
                   "aligner option min_correspondences must be >= 3, got ", min_correspondences);
  MAGIST3R_REQUIRE(min_inlier_ratio >= 0 && min_inlier_ratio <= 1,
                   "aligner option min_inlier_ratio (--merge-min-inliers) must be in [0, 1], got ", min_inlier_ratio);
  MAGIST3R_REQUIRE(max_relative_rms > 0, "aligner option max_relative_rms (--merge-max-rms) must be > 0, got ",
                   max_relative_rms);
  MAGIST3R_REQUIRE(rms_keep > 0 && rms_keep <= 1, "aligner option rms_keep (--merge-rms-keep) must be in (0, 1], got ",
                   rms_keep);
  MAGIST3R_REQUIRE(information_effective_points >= 1,
                   "aligner option information_effective_points must be >= 1");
  MAGIST3R_REQUIRE(ricp_voxel_relative > 0, "aligner option ricp_voxel_relative must be > 0");
  MAGIST3R_REQUIRE(ricp_refine_voxel_relative >= 0, "aligner option ricp_refine_voxel_relative must be >= 0");
  MAGIST3R_REQUIRE(ricp_max_iterations >= 1, "aligner option ricp_max_iterations must be >= 1");
  MAGIST3R_REQUIRE(ricp_confidence > 0 && ricp_confidence < 1,
                   "aligner option ricp_confidence must be in (0, 1)");
}

std::unique_ptr<SubmapAligner> CreateSubmapAligner(const std::string& name,
                                                   const AlignerOptions& options) {
  if (name == "overlap") return std::make_unique<OverlapAligner>(options);
  if (name == "ricp") return std::make_unique<RicpAligner>(options);
  ThrowError("unknown aligner '", name, "' (option --align): expected overlap or ricp");
}

Eigen::Matrix<double, 7, 7> PointAlignmentInformation(const Sim3d& target_from_source,
                                                      const std::vector<Eigen::Vector3d>& src,
                                                      const std::vector<double>& weights,
                                                      double sigma, int effective_points,
                                                      bool metric) {
  MAGIST3R_CHECK(src.size() == weights.size() && sigma > 0);
  Eigen::Matrix<double, 7, 7> H = Eigen::Matrix<double, 7, 7>::Zero();
  const Eigen::Matrix3d sR = target_from_source.scale * target_from_source.RotationMatrix();
  double total = 0;
  int n = 0;
  for (std::size_t i = 0; i < src.size(); ++i) {
    if (!(weights[i] > 0)) continue;
    // d/dd of T * Exp(d) * p at d = 0 is sR * [I, -[p]x, p].
    Eigen::Matrix<double, 3, 7> J;
    J.block<3, 3>(0, 0) = sR;
    J.block<3, 3>(0, 3) = -sR * Hat(src[i]);
    J.col(6) = sR * src[i];
    H += weights[i] * J.transpose() * J;
    total += weights[i];
    ++n;
  }
  if (total <= 0) return H;
  const double count = std::min(n, effective_points);
  H *= count / total / (sigma * sigma);
  if (metric) {
    H.row(6).setZero();
    H.col(6).setZero();
    H(6, 6) = 1e12;
  }
  return H;
}

}  // namespace magist3r
