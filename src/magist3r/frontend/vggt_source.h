// The `vggt` point-map source: the VGGT network (nn/vggt) on the window's RGB
// frames. Per frame it returns depth and its confidence at the network's
// resolution (width 518, crop mode), the intrinsics and `window_from_cam`
// from the pose encoding (VGGT's world frame is the window's first camera,
// scale arbitrary), point maps from the depth unprojected with the predicted
// cameras (more accurate than the point head, as the VGGT paper reports), and
// optionally the camera and patch tokens for learned components.
//
// One network serves every agent: Predict is serialised by a mutex, so
// ThreadSafe() is true and a run creates a single VggtSource.
#pragma once

#include <memory>
#include <mutex>

#include "magist3r/frontend/point_map_source.h"
#include "magist3r/nn/vggt/vggt_runner.h"

namespace magist3r {

class VggtSource : public PointMapSource {
 public:
  // Loads the weights; throws magist3r::Error saying where to get and how to
  // convert the released checkpoint when options.weights is missing.
  explicit VggtSource(const VggtRunnerOptions& options);
  std::string name() const override { return "vggt"; }
  bool NeedsDepth() const override { return false; }
  bool ThreadSafe() const override { return true; }
  bool SupportsJointWindows() const override { return true; }
  WindowPrediction Predict(const WindowInput& input) override;

 private:
  std::unique_ptr<VggtRunner> runner_;
  bool keep_tokens_ = false;
  std::mutex mutex_;
};

}  // namespace magist3r
