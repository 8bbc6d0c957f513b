// The `points` merge: the verified loop's own estimate, from the 3D-3D
// feature matches (RANSAC + IRLS) that verification already fitted.
#include "magist3r/map/loop_merger.h"
#include "magist3r/util/check.h"

namespace magist3r {
namespace {

class PointsMerger final : public LoopMerger {
 public:
  MergeStrategy strategy() const override { return MergeStrategy::kPoints; }
  LoopMergeResult Merge(const LoopMergeInput& input) override {
    MAGIST3R_CHECK(input.verification != nullptr && input.verification->verified);
    LoopMergeResult r;
    r.success = true;
    r.query_from_candidate = input.verification->query_submap_from_candidate_submap;
    r.information = input.verification->information;
    return r;
  }
};

}  // namespace

std::unique_ptr<LoopMerger> CreatePointsMerger() { return std::make_unique<PointsMerger>(); }

}  // namespace magist3r
