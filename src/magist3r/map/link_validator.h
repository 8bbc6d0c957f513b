// The free-space check before two components are linked: the points of each
// side, moved by the proposed link, are projected into the other side's
// keyframes; a point clearly in front of what a keyframe saw (by more than
// `tolerance` of the depth, alignment/depth_consistency) contradicts the link.
// Look-alike places pass single-view verification, but their surroundings
// contradict each other. The link is refused when more than max_violation of
// the comparable points contradict it.
//
// Cost is bounded: only the max_views submaps of each side nearest to the
// loop take part (as views and as points), max_points_per_submap points each,
// so a check costs at most 2 * max_views^2 * max_points_per_submap
// projections however large the components grow (twice that with
// self_margin, which projects each side into its own views too when the
// pooled share exceeds max_violation).
#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>

#include "magist3r/frontend/submap.h"
#include "magist3r/geometry/sim3d.h"
#include "magist3r/loop/orb_features.h"

namespace magist3r {

struct LinkValidatorOptions {
  // A point violates a view's free space when it lies in front of what the
  // view saw by more than this share of the depth. 0.2: the vggt-like
  // source's depth errors of two submaps (noise, distortion, bias) reach 10 %
  // together; a false link cuts through walls and furniture by far more.
  double tolerance = 0.2;
  // The link is refused when more than this share of all comparable points
  // (both directions pooled) contradict it ...
  double max_violation = 0.05;
  // ... or when one view (a keyframe of either side, with at least
  // min_view_points comparable points) has more than this share of the other
  // side's points in its free space. A look-alike place agrees inside the
  // repeated room and contradicts through its doors: pooled, the views that
  // see the difference are diluted by those that do not. Chosen on the tuning
  // split and the look-alike scenes (docs/benchmarks.md, "Linking"): true
  // links read up to 4 % pooled and 18 % in their worst view, look-alike
  // ones 6.5-12 % pooled and 32-38 % in their worst view.
  double max_view_violation = 0.25;
  int min_view_points = 200;
  int max_views = 16;
  int max_points_per_submap = 2000;
  // Only points whose confidence is at least this quantile of their submap's
  // confidences take part (0: every point). Low-confidence points are where a
  // 3R model errs most (far surfaces, depth edges, grazing views), and they
  // contradict a true link as often as a false one.
  double min_confidence_quantile = 0.0;
  // The keyframe depth maps the check projects into are at most this wide
  // (0: as predicted). The agent resizes the keyframe's depth (nearest
  // neighbour, the camera scaled with it) before sending: at 256 px a
  // comparison's 3x3 neighbourhood still spans a few centimetres at room
  // depths, and a 518 x 388 keyframe's depth costs a quarter of the bytes.
  int depth_width = 256;
  // Also project into the other views of each submap (LinkView::features,
  // their coarse depth maps; several views per submap, OrbOptions::views),
  // so that a look-alike place has more chances to contradict itself early,
  // when each side has few submaps. Off: on the tuning split (--loop-views
  // 3) it refused one true apartment link and none of the look-alike links
  // it was meant for (docs/benchmarks.md, "Several views per submap").
  bool use_other_views = false;
  // Relative to each side's own consistency (0: off, the limits above
  // alone). A side drifts: far from the loop, its submaps contradict one
  // another too, and a rigid link cannot undo that. With a margin m, the
  // pooled limit is max(max_violation, m + the larger side's own violation),
  // where a side's own violation is its points in its own views (each
  // submap's points out of its own view). The worst-view limit stays. Off:
  // docs/benchmarks.md, "Free-space violations by distance to the loop".
  double self_margin = 0;
  void Check() const;
};

// One submap of a side and where that side's frame puts it.
struct LinkView {
  const Submap* submap = nullptr;
  Sim3d world_from_submap;
  // The submap's loop features, when their other views (coarse depth in the
  // submap frame) should take part as views too; may be null.
  const KeyframeFeatures* features = nullptr;
};

struct LinkValidation {
  bool ok = true;
  double violation = 0;     // share of comparable points that contradict the link
  std::int64_t comparable = 0;
  // The largest share of one view (with min_view_points comparable points).
  double worst_view_violation = 0;
  int views_fixed = 0, views_moved = 0;  // submaps that took part per side
  int other_views = 0;  // other views (LinkValidatorOptions::use_other_views) that took part
  // The larger side's own violation (LinkValidatorOptions::self_margin; -1:
  // not measured: the option is off, or the pooled share is within
  // max_violation anyway) and the pooled limit that applied.
  double self_violation = -1;
  double pooled_limit = 0;
  std::string failure;
};

class LinkValidator {
 public:
  explicit LinkValidator(const LinkValidatorOptions& options);
  // `moved` goes into `fixed`'s frame by T; `fixed_anchor` / `moved_anchor`:
  // the loop's ends (in their own side's frame), to pick the views nearest
  // to the loop.
  LinkValidation Validate(const std::vector<LinkView>& fixed, const std::vector<LinkView>& moved,
                          const Sim3d& T, const Eigen::Vector3d& fixed_anchor,
                          const Eigen::Vector3d& moved_anchor) const;

 private:
  LinkValidatorOptions options_;
};

}  // namespace magist3r
