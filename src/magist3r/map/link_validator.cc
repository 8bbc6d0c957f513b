#include "magist3r/map/link_validator.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <cstdio>
#include <numeric>
#include <string>

#include "magist3r/alignment/depth_consistency.h"
#include "magist3r/util/check.h"

namespace magist3r {

void LinkValidatorOptions::Check() const {
  MAGIST3R_REQUIRE(tolerance > 0 && tolerance < 1, "--free-space-tolerance must be in (0, 1), got ",
                   tolerance);
  MAGIST3R_REQUIRE(max_violation >= 0 && max_violation <= 1,
                   "--free-space-max-violation must be in [0, 1], got ", max_violation);
  MAGIST3R_REQUIRE(max_view_violation >= 0 && max_view_violation <= 1,
                   "--free-space-max-view-violation must be in [0, 1], got ", max_view_violation);
  MAGIST3R_REQUIRE(min_view_points >= 1, "option free_space_min_view_points must be >= 1, got ", min_view_points);
  MAGIST3R_REQUIRE(max_views >= 1, "--free-space-max-views must be >= 1, got ", max_views);
  MAGIST3R_REQUIRE(max_points_per_submap >= 1, "option free_space_max_points must be >= 1, got ",
                   max_points_per_submap);
  MAGIST3R_REQUIRE(min_confidence_quantile >= 0 && min_confidence_quantile < 1,
                   "--free-space-min-confidence-quantile must be in [0, 1), got ", min_confidence_quantile);
  MAGIST3R_REQUIRE(self_margin >= 0 && self_margin < 1, "--free-space-self-margin must be in [0, 1), got ",
                   self_margin);
  MAGIST3R_REQUIRE(depth_width == 0 || depth_width >= 16, "--free-space-depth-width must be 0 (as predicted) or >= 16, got ",
                   depth_width);
}

LinkValidator::LinkValidator(const LinkValidatorOptions& options) : options_(options) { options_.Check(); }

namespace {

std::string Percent(double share) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.1f", 100 * share);
  return buf;
}

// The views of a side nearest to `anchor` (by their submap origin), in `T`'s frame.
std::vector<LinkView> Nearest(const std::vector<LinkView>& views, const Eigen::Vector3d& anchor,
                              int count, const Sim3d& T) {
  std::vector<int> order(views.size());
  std::iota(order.begin(), order.end(), 0);
  auto dist = [&](int i) { return (views[i].world_from_submap.translation - anchor).squaredNorm(); };
  if (static_cast<int>(order.size()) > count) {
    std::nth_element(order.begin(), order.begin() + count, order.end(),
                     [&](int a, int b) { return dist(a) < dist(b) || (dist(a) == dist(b) && a < b); });
    order.resize(count);
    std::sort(order.begin(), order.end());
  }
  std::vector<LinkView> out;
  for (int i : order) out.push_back({views[i].submap, T * views[i].world_from_submap, views[i].features});
  return out;
}

// The confidence below which a submap's points are left out: its
// `quantile`-th confidence (-inf when every point takes part).
float ConfidenceFloor(const PointCloud& cloud, double quantile) {
  if (quantile <= 0 || !cloud.HasConfidence() || cloud.confidence.empty()) return -std::numeric_limits<float>::infinity();
  std::vector<float> c = cloud.confidence;
  const std::size_t k = std::min(c.size() - 1, static_cast<std::size_t>(quantile * static_cast<double>(c.size())));
  std::nth_element(c.begin(), c.begin() + static_cast<std::ptrdiff_t>(k), c.end());
  return c[k];
}

// Every point of `points` against every view of `views`: one count per view,
// appended to `per_view`.
// (With other_views, also into each view's other views; their count is
// added to *other_views.)
void Project(const std::vector<LinkView>& points, const std::vector<LinkView>& views, double tolerance,
             int max_points, double quantile, bool other_views, std::vector<DepthConsistency>* per_view,
             int* num_other_views, bool skip_own_view = false) {
  std::vector<float> floors;
  for (const LinkView& p : points) floors.push_back(ConfidenceFloor(p.submap->points, quantile));
  // One depth map (camera, its pose in the view's submap) against every point.
  auto project = [&](const LinkView& v, const PinholeCamera& camera, const Rigid3d& submap_from_cam,
                     const DepthImage& depth) {
    const Sim3d cam_from_world = (v.world_from_submap * Sim3d(submap_from_cam)).Inverse();
    DepthConsistency view;
    for (std::size_t j = 0; j < points.size(); ++j) {
      if (skip_own_view && points[j].submap == v.submap) continue;
      const PointCloud& cloud = points[j].submap->points;
      const Sim3d to_cam = cam_from_world * points[j].world_from_submap;
      const bool filter = std::isfinite(floors[j]);
      const std::size_t step = std::max<std::size_t>(1, cloud.size() / max_points);
      for (std::size_t i = 0; i < cloud.size(); i += step) {
        if (filter && cloud.confidence[i] < floors[j]) continue;
        view.Add(CompareWithDepth(to_cam * cloud.points[i].cast<double>(), camera, depth, tolerance));
      }
    }
    per_view->push_back(view);
  };
  for (const LinkView& v : views) {
    const DenseFrame* kf = v.submap->Dense(v.submap->Keyframe().frame);
    if (kf != nullptr && !kf->depth.empty()) project(v, kf->camera, kf->submap_from_cam, kf->depth);
    if (!other_views || v.features == nullptr) continue;
    for (const KeyframeFeatures& o : v.features->other_views) {
      if (o.coarse_depth.empty()) continue;
      project(v, o.coarse_camera, o.submap_from_cam, o.coarse_depth);
      ++*num_other_views;
    }
  }
}

}  // namespace

LinkValidation LinkValidator::Validate(const std::vector<LinkView>& fixed, const std::vector<LinkView>& moved,
                                       const Sim3d& T, const Eigen::Vector3d& fixed_anchor,
                                       const Eigen::Vector3d& moved_anchor) const {
  const std::vector<LinkView> f = Nearest(fixed, fixed_anchor, options_.max_views, Sim3d());
  const std::vector<LinkView> m = Nearest(moved, moved_anchor, options_.max_views, T);
  const double q = options_.min_confidence_quantile;
  std::vector<DepthConsistency> per_view;
  int other = 0;
  Project(m, f, options_.tolerance, options_.max_points_per_submap, q, options_.use_other_views, &per_view, &other);
  Project(f, m, options_.tolerance, options_.max_points_per_submap, q, options_.use_other_views, &per_view, &other);
  DepthConsistency c;  // pooled
  for (const DepthConsistency& v : per_view) c.Add(v);
  LinkValidation out;
  out.views_fixed = static_cast<int>(f.size());
  out.views_moved = static_cast<int>(m.size());
  out.other_views = other;
  out.comparable = c.Comparable();
  out.violation = c.ViolationRatio();
  for (const DepthConsistency& v : per_view)
    if (v.Comparable() >= options_.min_view_points)
      out.worst_view_violation = std::max(out.worst_view_violation, v.ViolationRatio());
  out.pooled_limit = options_.max_violation;
  if (options_.self_margin > 0 && out.violation > options_.max_violation) {
    // Each side's points in its own views: how far the side already
    // contradicts itself where the check looks. Only measured when it can
    // matter (the limit is never below max_violation).
    out.self_violation = 0;
    for (const std::vector<LinkView>* side : {&f, &m}) {
      std::vector<DepthConsistency> own;
      int unused = 0;
      Project(*side, *side, options_.tolerance, options_.max_points_per_submap, q, false, &own, &unused, true);
      DepthConsistency pooled;
      for (const DepthConsistency& v : own) pooled.Add(v);
      out.self_violation = std::max(out.self_violation, pooled.ViolationRatio());
    }
    out.pooled_limit = std::max(out.pooled_limit, options_.self_margin + out.self_violation);
  }
  out.ok = out.violation <= out.pooled_limit && out.worst_view_violation <= options_.max_view_violation;
  if (out.violation > out.pooled_limit)
    out.failure = StrCat("link refused: ", Percent(out.violation), "% of the points contradict what the other side saw",
                         out.self_violation >= 0
                             ? StrCat(" (limit ", Percent(out.pooled_limit), "%: the sides contradict themselves at ",
                                      Percent(out.self_violation), "%)")
                             : std::string());
  else if (!out.ok)
    out.failure = StrCat("link refused: one view has ", Percent(out.worst_view_violation),
                         "% of the other side's points in its free space");
  return out;
}

}  // namespace magist3r
