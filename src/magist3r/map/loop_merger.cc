#include "magist3r/map/loop_merger.h"

#include "magist3r/util/check.h"

namespace magist3r {

MergeStrategy ParseMergeStrategy(const std::string& name) {
  if (name == "points") return MergeStrategy::kPoints;
  if (name == "ricp") return MergeStrategy::kRicp;
  if (name == "joint") return MergeStrategy::kJoint;
  ThrowError("--merge: unknown inter-agent merge '", name, "' (expected points, ricp or joint)");
}

std::string MergeStrategyName(MergeStrategy strategy) {
  switch (strategy) {
    case MergeStrategy::kPoints: return "points";
    case MergeStrategy::kRicp: return "ricp";
    case MergeStrategy::kJoint: return "joint";
  }
  return "?";
}

void LoopMergerOptions::Check() const {
  aligner.Check();
  MAGIST3R_REQUIRE(joint_frames_per_side >= 1, "--joint-frames must be >= 1, got ",
                   joint_frames_per_side);
  MAGIST3R_REQUIRE(joint_max_rotation_deg > 0, "option joint_max_rotation_deg must be > 0, got ",
                   joint_max_rotation_deg);
  MAGIST3R_REQUIRE(joint_max_scale_ratio > 0, "option joint_max_scale_ratio must be > 0, got ",
                   joint_max_scale_ratio);
  MAGIST3R_REQUIRE(joint_max_translation_relative > 0,
                   "option joint_max_translation_relative must be > 0, got ",
                   joint_max_translation_relative);
}

std::unique_ptr<LoopMerger> CreateLoopMerger(MergeStrategy strategy, const LoopMergerOptions& options,
                                             JointPredictor joint) {
  options.Check();
  switch (strategy) {
    case MergeStrategy::kPoints: return CreatePointsMerger();
    case MergeStrategy::kRicp: return CreateRicpMerger(options);
    case MergeStrategy::kJoint:
      MAGIST3R_REQUIRE(joint != nullptr,
                       "--merge joint needs a point-map source that predicts windows of several "
                       "agents' frames (simulated or vggt)");
      return CreateJointMerger(options, std::move(joint));
  }
  MAGIST3R_CHECK(false, "unknown merge strategy ", static_cast<int>(strategy));
  return nullptr;
}

}  // namespace magist3r
