#include "magist3r/eval/reconstruction_eval.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include <nanoflann.hpp>

#include "magist3r/util/check.h"
#include "magist3r/util/thread_pool.h"

namespace magist3r {

namespace {
struct CloudAdaptor {
  const std::vector<Eigen::Vector3f>* points;
  std::size_t kdtree_get_point_count() const { return points->size(); }
  float kdtree_get_pt(std::size_t i, std::size_t dim) const { return (*points)[i][dim]; }
  template <class BBox>
  bool kdtree_get_bbox(BBox&) const {
    return false;
  }
};
using KdTree = nanoflann::KDTreeSingleIndexAdaptor<nanoflann::L2_Simple_Adaptor<float, CloudAdaptor>,
                                                   CloudAdaptor, 3, std::size_t>;

double Median(std::vector<double> v) {
  if (v.empty()) return 0;
  const std::size_t m = v.size() / 2;
  std::nth_element(v.begin(), v.begin() + m, v.end());
  const double hi = v[m];
  if (v.size() % 2) return hi;
  return 0.5 * (*std::max_element(v.begin(), v.begin() + m) + hi);
}

double Mean(const std::vector<double>& v) {
  double s = 0;
  for (double x : v) s += x;
  return v.empty() ? 0.0 : s / v.size();
}

double FractionBelow(const std::vector<double>& v, double t) {
  std::size_t c = 0;
  for (double x : v) c += x < t;
  return v.empty() ? 0.0 : static_cast<double>(c) / v.size();
}

std::vector<Eigen::Vector3f> Finite(const std::vector<Eigen::Vector3f>& p) {
  std::vector<Eigen::Vector3f> out;
  out.reserve(p.size());
  for (const auto& x : p)
    if (x.allFinite()) out.push_back(x);
  return out;
}
}  // namespace

struct PointKdTree::Impl {
  std::vector<Eigen::Vector3f> points;
  CloudAdaptor adaptor;
  std::unique_ptr<KdTree> tree;
};

PointKdTree::PointKdTree(std::vector<Eigen::Vector3f> points) : impl_(std::make_unique<Impl>()) {
  impl_->points = std::move(points);
  impl_->adaptor.points = &impl_->points;
  impl_->tree = std::make_unique<KdTree>(3, impl_->adaptor,
                                         nanoflann::KDTreeSingleIndexAdaptorParams(16));
}

PointKdTree::~PointKdTree() = default;

std::size_t PointKdTree::size() const { return impl_->points.size(); }

std::pair<std::size_t, double> PointKdTree::Nearest(const Eigen::Vector3f& query) const {
  MAGIST3R_CHECK(!impl_->points.empty(), "nearest neighbour in an empty tree");
  std::size_t index = 0;
  float dist_sq = 0;
  nanoflann::KNNResultSet<float, std::size_t> result(1);
  result.init(&index, &dist_sq);
  impl_->tree->findNeighbors(result, query.data(), nanoflann::SearchParams());
  // The tree works in float; the distance is recomputed in double.
  return {index, (query.cast<double>() - impl_->points[index].cast<double>()).norm()};
}

double PointKdTree::NearestOtherDistance(std::size_t i) const {
  MAGIST3R_CHECK(i < impl_->points.size(), "point index out of range");
  if (impl_->points.size() < 2) return std::numeric_limits<double>::infinity();
  std::size_t index[2] = {0, 0};
  float dist_sq[2] = {0, 0};
  nanoflann::KNNResultSet<float, std::size_t> result(2);
  result.init(index, dist_sq);
  impl_->tree->findNeighbors(result, impl_->points[i].data(), nanoflann::SearchParams());
  const std::size_t j = index[0] == i ? index[1] : index[0];
  return (impl_->points[i].cast<double>() - impl_->points[j].cast<double>()).norm();
}

std::vector<double> PointKdTree::NearestDistances(const std::vector<Eigen::Vector3f>& queries,
                                                  int num_threads) const {
  std::vector<double> out(queries.size());
  constexpr std::size_t kChunk = 4096;
  const std::size_t chunks = (queries.size() + kChunk - 1) / kChunk;
  ParallelFor(
      0, chunks,
      [&](std::size_t c) {
        const std::size_t end = std::min(queries.size(), (c + 1) * kChunk);
        for (std::size_t i = c * kChunk; i < end; ++i) out[i] = Nearest(queries[i]).second;
      },
      num_threads);
  return out;
}

void ReconstructionOptions::Check() const {
  MAGIST3R_REQUIRE(std::isfinite(completion_threshold) && completion_threshold > 0,
                   "--completion-threshold must be positive, got ",
                   completion_threshold);
  MAGIST3R_REQUIRE(std::isfinite(fscore_threshold) && fscore_threshold > 0,
                   "--fscore-threshold must be positive, got ",
                   fscore_threshold);
}

ReconstructionMetrics EvaluateReconstruction(const std::vector<Eigen::Vector3f>& est_in,
                                             const std::vector<Eigen::Vector3f>& gt_in,
                                             const ReconstructionOptions& options) {
  options.Check();
  std::vector<Eigen::Vector3f> est = Finite(est_in), gt = Finite(gt_in);
  MAGIST3R_REQUIRE(!est.empty(), "the estimated point cloud has no (finite) points");
  MAGIST3R_REQUIRE(!gt.empty(), "the ground-truth point cloud has no (finite) points");
  ReconstructionMetrics m;
  m.num_est_points = est.size();
  m.num_gt_points = gt.size();
  m.completion_threshold = options.completion_threshold;
  m.fscore_threshold = options.fscore_threshold;
  std::vector<double> est_to_gt, gt_to_est;
  {
    const PointKdTree gt_tree(gt);
    est_to_gt = gt_tree.NearestDistances(est, options.num_threads);
  }
  {
    const PointKdTree est_tree(std::move(est));
    gt_to_est = est_tree.NearestDistances(gt, options.num_threads);
  }
  m.accuracy = Mean(est_to_gt);
  m.accuracy_median = Median(est_to_gt);
  m.completeness = Mean(gt_to_est);
  m.completeness_median = Median(gt_to_est);
  m.completion_ratio = FractionBelow(gt_to_est, options.completion_threshold);
  m.precision = FractionBelow(est_to_gt, options.fscore_threshold);
  m.recall = FractionBelow(gt_to_est, options.fscore_threshold);
  m.fscore = m.precision + m.recall > 0
                 ? 2 * m.precision * m.recall / (m.precision + m.recall)
                 : 0.0;
  return m;
}

std::vector<Eigen::Vector3f> TransformPoints(const Sim3d& gt_from_est,
                                             const std::vector<Eigen::Vector3f>& points) {
  std::vector<Eigen::Vector3f> out(points.size());
  const Eigen::Matrix3d sR = gt_from_est.scale * gt_from_est.RotationMatrix();
  for (std::size_t i = 0; i < points.size(); ++i)
    out[i] = (sR * points[i].cast<double>() + gt_from_est.translation).cast<float>();
  return out;
}

}  // namespace magist3r
