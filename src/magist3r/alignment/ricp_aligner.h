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

// Local refinement of an estimate that is already close (a verified loop's
// Sim(3) from a few dozen feature matches): point-to-plane ICP on the two
// submaps' clouds, coarse to fine, rigid on the source moved by `initial`
// (target_from_source), so the initial scale is kept (point-to-point ICP with
// scale shrinks towards the overlap when the clouds overlap in part). The
// refined estimate is kept only when it stays near the initial one (the gates
// below) and enough of the source's cloud finds a partner; otherwise the
// result fails and names the gate.
struct IcpRefineOptions {
  // Voxel of the first ICP pass relative to the target's median depth, halved
  // each pass down to final_voxel_relative.
  double voxel_relative = 0.04;
  double final_voxel_relative = 0.02;
  // Correspondences within distance_factor voxels.
  double distance_factor = 2.0;
  int max_iterations = 30;  // per pass
  // Fewer ICP correspondences than this (at the final voxel), or than
  // min_fitness of the source's downsampled points, is a failure.
  int min_correspondences = 200;
  double min_fitness = 0.1;
  // The refinement may move the estimate at most this far: rotation, and the
  // displacement of the source's overlapping points relative to the target's
  // median depth.
  double max_rotation_deg = 5.0;
  double max_translation_relative = 0.15;
  int information_effective_points = 200;

  void Check() const;  // throws magist3r::Error naming the field
};

SubmapAlignment RefineAlignmentIcp(const Submap& target, const Submap& source, const Sim3d& initial,
                                   const IcpRefineOptions& options);

class RicpAligner : public SubmapAligner {
 public:
  explicit RicpAligner(const AlignerOptions& options);
  std::string name() const override { return "ricp"; }
  SubmapAlignment Align(const Submap& target, const Submap& source) override;

 private:
  AlignerOptions options_;
};

}  // namespace magist3r
