#include "magist3r/geometry/ransac.h"

#include "magist3r/geometry/umeyama.h"
#include "magist3r/util/check.h"

namespace magist3r {

void RansacOptions::Check() const {
  MAGIST3R_REQUIRE(std::isfinite(max_error) && max_error > 0,
                   "RansacOptions.max_error must be positive, got ", max_error);
  MAGIST3R_REQUIRE(confidence > 0 && confidence < 1,
                   "RansacOptions.confidence must be in (0, 1), got ", confidence);
  MAGIST3R_REQUIRE(min_iterations >= 0, "RansacOptions.min_iterations must be >= 0, got ",
                   min_iterations);
  MAGIST3R_REQUIRE(max_iterations >= 1 && max_iterations >= min_iterations,
                   "RansacOptions.max_iterations must be >= 1 and >= min_iterations (",
                   min_iterations, "), got ", max_iterations);
  MAGIST3R_REQUIRE(local_optimization_iterations >= 0,
                   "RansacOptions.local_optimization_iterations must be >= 0, got ",
                   local_optimization_iterations);
}

int RansacRequiredIterations(double inlier_ratio, int sample_size, double confidence,
                             int max_iterations) {
  if (inlier_ratio <= 0) return max_iterations;
  const double p_good = std::pow(std::min(inlier_ratio, 1.0), sample_size);
  if (p_good >= 1.0) return 1;
  const double denom = std::log1p(-p_good);  // log(1 - w^k) < 0
  if (denom == 0) return max_iterations;
  const double n = std::ceil(std::log1p(-confidence) / denom);
  if (!(n < max_iterations)) return max_iterations;
  return std::max(1, static_cast<int>(n));
}

namespace {

void Split(const std::vector<PointCorrespondence>& samples, std::vector<Eigen::Vector3d>* src,
           std::vector<Eigen::Vector3d>* dst) {
  src->resize(samples.size());
  dst->resize(samples.size());
  for (std::size_t i = 0; i < samples.size(); ++i) {
    (*src)[i] = samples[i].src;
    (*dst)[i] = samples[i].dst;
  }
}

std::vector<PointCorrespondence> Zip(const std::vector<Eigen::Vector3d>& src,
                                     const std::vector<Eigen::Vector3d>& dst) {
  MAGIST3R_CHECK(src.size() == dst.size(), "src has ", src.size(), " points, dst ", dst.size());
  std::vector<PointCorrespondence> out(src.size());
  for (std::size_t i = 0; i < src.size(); ++i) out[i] = {src[i], dst[i]};
  return out;
}

template <typename Model>
void PointResiduals(const Model& model, const std::vector<PointCorrespondence>& data,
                    std::vector<double>* residuals) {
  residuals->resize(data.size());
  for (std::size_t i = 0; i < data.size(); ++i)
    (*residuals)[i] = (data[i].dst - model * data[i].src).norm();
}

}  // namespace

std::vector<Sim3d> Sim3PointEstimator::Estimate(const std::vector<Sample>& samples) const {
  std::vector<Eigen::Vector3d> src, dst;
  Split(samples, &src, &dst);
  const Sim3Alignment a = EstimateSim3(src, dst);
  if (!a.success) return {};
  return {a.dst_from_src};
}

void Sim3PointEstimator::Residuals(const Model& model, const std::vector<Sample>& data,
                                   std::vector<double>* residuals) const {
  PointResiduals(model, data, residuals);
}

std::vector<Rigid3d> Rigid3PointEstimator::Estimate(const std::vector<Sample>& samples) const {
  std::vector<Eigen::Vector3d> src, dst;
  Split(samples, &src, &dst);
  const Rigid3Alignment a = EstimateRigid3(src, dst);
  if (!a.success) return {};
  return {a.dst_from_src};
}

void Rigid3PointEstimator::Residuals(const Model& model, const std::vector<Sample>& data,
                                     std::vector<double>* residuals) const {
  PointResiduals(model, data, residuals);
}

RansacResult<Sim3d> EstimateSim3Ransac(const std::vector<Eigen::Vector3d>& src,
                                       const std::vector<Eigen::Vector3d>& dst,
                                       const RansacOptions& options) {
  return RANSAC<Sim3PointEstimator>(options).Estimate(Zip(src, dst));
}

RansacResult<Rigid3d> EstimateRigid3Ransac(const std::vector<Eigen::Vector3d>& src,
                                           const std::vector<Eigen::Vector3d>& dst,
                                           const RansacOptions& options) {
  return RANSAC<Rigid3PointEstimator>(options).Estimate(Zip(src, dst));
}

}  // namespace magist3r
