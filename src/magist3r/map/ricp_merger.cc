// The `ricp` merge: FPFH RANSAC + ICP between the two submaps' clouds
// (alignment/ricp_aligner), independent of the feature matches.
#include "magist3r/map/loop_merger.h"
#include "magist3r/util/check.h"

namespace magist3r {
namespace {

class RicpMerger final : public LoopMerger {
 public:
  explicit RicpMerger(const LoopMergerOptions& options)
      : aligner_(CreateSubmapAligner("ricp", options.aligner)) {}
  MergeStrategy strategy() const override { return MergeStrategy::kRicp; }
  LoopMergeResult Merge(const LoopMergeInput& input) override {
    MAGIST3R_CHECK(input.query != nullptr && input.candidate != nullptr);
    const SubmapAlignment a = aligner_->Align(*input.query, *input.candidate);
    LoopMergeResult r;
    r.success = a.success;
    if (!a.success) r.failure = "ricp: " + a.failure;
    r.query_from_candidate = a.target_from_source;
    r.information = a.information;
    return r;
  }

 private:
  std::unique_ptr<SubmapAligner> aligner_;
};

}  // namespace

std::unique_ptr<LoopMerger> CreateRicpMerger(const LoopMergerOptions& options) {
  return std::make_unique<RicpMerger>(options);
}

}  // namespace magist3r
