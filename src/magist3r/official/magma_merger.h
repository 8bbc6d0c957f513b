// MAGMA (nn/magma/magma_runner.h) as the official pipeline's Merger. Header
// only: the official library builds without LibTorch, and only what links
// magist3r_nn (the command line, the tests) includes this.
#pragma once

#include <utility>

#include "magist3r/nn/magma/magma_runner.h"
#include "magist3r/official/reconstructor.h"

namespace magist3r::official {

class MagmaMerger : public Merger {
 public:
  explicit MagmaMerger(MagmaRunner& runner) : runner_(runner) {}
  MergeOutput Merge(const MergeInput& in) override {
    MagmaInput m;
    m.num_refs = in.num_refs;
    m.num_new = in.num_new;
    m.ref_pts = in.ref_pts;
    m.src_pts = in.src_pts;
    m.vggt_tokens = in.vggt_tokens;
    m.pose_tokens = in.pose_tokens;
    m.salad_tokens = in.salad_tokens;
    MagmaResult r = runner_.Run(m);
    seconds += r.seconds;
    ++merges;
    return MergeOutput{std::move(r.pts3d), std::move(r.conf), std::move(r.pose_enc)};
  }
  double seconds = 0;  // network time of all merges
  int merges = 0;

 private:
  MagmaRunner& runner_;
};

}  // namespace magist3r::official
