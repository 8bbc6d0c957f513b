// The `ricp` aligner (the MAGiSt3R paper's RICP baseline): global
// registration of the two submap clouds by RANSAC on FPFH feature matches,
// refined by point-to-point ICP, both with scale (Open3D). Needs no shared
// frames, so it also serves between agents. Because the two submaps have
// different unknown scales, the source cloud is first rescaled by the ratio of
// the median depths, and feature radii are relative to the target's median
// depth (ricp_voxel_relative).
#pragma once

#include "magist3r/alignment/submap_aligner.h"

namespace magist3r {

class RicpAligner : public SubmapAligner {
 public:
  explicit RicpAligner(const AlignerOptions& options);
  std::string name() const override { return "ricp"; }
  SubmapAlignment Align(const Submap& target, const Submap& source) override;

 private:
  AlignerOptions options_;
};

}  // namespace magist3r
