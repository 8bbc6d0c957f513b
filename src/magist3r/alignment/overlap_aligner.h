// The `overlap` aligner: the two submaps share frames (the last frames of the
// earlier window are the first of the next). The same pixel of the same frame
// is a correspondence: its point in the source frame (source's point map) and
// in the target frame (target's point map), weighted by the product of both
// confidences. Solved in closed form (weighted Umeyama, Sim(3), or SE(3) when
// both submaps are metric) and refined with IRLS under a Huber kernel, as
// VGGT-Long does. Needs the shared frames' dense data in both submaps.
#pragma once

#include "magist3r/alignment/submap_aligner.h"

namespace magist3r {

class OverlapAligner : public SubmapAligner {
 public:
  explicit OverlapAligner(const AlignerOptions& options);
  std::string name() const override { return "overlap"; }
  SubmapAlignment Align(const Submap& target, const Submap& source) override;

 private:
  AlignerOptions options_;
};

}  // namespace magist3r
