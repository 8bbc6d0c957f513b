// The official pipeline's FeatureSource on one of magist3r's point-map
// sources (frontend/point_map_source.h): each window's prediction cut to the
// centre square and sampled at res x res (nearest pixel, as recon.py resizes
// the point maps; the confidence is sampled the same way here, where recon.py
// resizes it bilinearly), cam_points from the window frame, and the MAGMA
// tokens and SALAD descriptor from the prediction's feature tensors
// ("vggt_tokens" [grid^2, vggt_dim], "pose_tokens" [n, vggt_dim],
// "salad_tokens" [grid^2, salad_dim], "salad_descriptor" [D]).
//
// Sources that compute no tokens (simulated, rgbd, vggt) are refused unless
// synthetic_tokens is set: then every frame gets pseudo-random tokens and a
// random unit descriptor (seeded by the frame). That is only good for
// exercising the pipeline's logic: MAGMA cannot register anything from them,
// so the fallbacks place the windows.
#pragma once

#include <string>
#include <vector>

#include "magist3r/frontend/point_map_source.h"
#include "magist3r/io/dataset.h"
#include "magist3r/official/reconstructor.h"

namespace magist3r::official {

struct TokenSizes {
  int grid = 14, vggt_dim = 2048, num_pose_tokens = 17, salad_dim = 768, descriptor_dim = 8448;
};

class PointMapFeatureSource : public FeatureSource {
 public:
  PointMapFeatureSource(PointMapSource& source, const AgentSequence& sequence, int res, const TokenSizes& sizes,
                        bool synthetic_tokens);
  std::vector<FrameFeatures> Predict(const std::vector<int>& frames) override;
  // The features of a prediction of `frames` made elsewhere (the source's own
  // Predict on a window of these frames).
  std::vector<FrameFeatures> FeaturesOf(const WindowPrediction& prediction, const std::vector<int>& frames) const;
  // Tokens and descriptors absent from the prediction are left empty (for
  // BackboneTokensSource, which fills them from the backbones).
  void LeaveMissingTokensEmpty() { leave_tokens_empty_ = true; }

 private:
  PointMapSource& source_;
  const AgentSequence& sequence_;
  int res_;
  TokenSizes sizes_;
  bool synthetic_tokens_;
  bool leave_tokens_empty_ = false;
  int calls_ = 0;
};

}  // namespace magist3r::official
