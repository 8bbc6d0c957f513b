// The `vggt-omega` point-map source: VGGT-Omega (nn/vggt_omega, the MAGiSt3R
// release's backbone) on the window's RGB frames, preprocessed as the
// reference's load_and_preprocess_images ("balanced" at 416 px by default, the
// release's resolution). Per frame: depth and confidence at the network's
// resolution, the intrinsics and window_from_cam from the pose encoding (the
// window's first camera is the frame, scale arbitrary), point maps from the
// depth, and with keep_tokens the final layer's patch tokens
// ("vggt_patch_tokens" [h*w, 2C]) and camera and register tokens
// ("pose_tokens" [17, 2C]), what MAGMA reads. One network serves every agent.
#pragma once

#include <memory>
#include <mutex>
#include <string>

#include "magist3r/frontend/point_map_source.h"
#include "magist3r/nn/vggt_omega/vggt_omega_runner.h"

namespace magist3r {

struct VggtOmegaSourceOptions {
  VggtOmegaRunnerOptions runner;
  std::string mode = "balanced";  // or max_size
  int resolution = 416;
  bool keep_tokens = false;

  // Throws magist3r::Error naming the bad option.
  void Check() const;
};

class VggtOmegaSource : public PointMapSource {
 public:
  explicit VggtOmegaSource(const VggtOmegaSourceOptions& options);
  std::string name() const override { return "vggt-omega"; }
  bool NeedsDepth() const override { return false; }
  bool ThreadSafe() const override { return true; }
  bool SupportsJointWindows() const override { return true; }
  WindowPrediction Predict(const WindowInput& input) override;

 private:
  VggtOmegaSourceOptions options_;
  std::unique_ptr<VggtOmegaRunner> runner_;
  std::mutex mutex_;
};

}  // namespace magist3r
