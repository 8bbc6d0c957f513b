// The SALAD network in LibTorch (internal to src/magist3r/nn): DINOv2 backbone
// and the SALAD aggregator, under the state_dict names of the released
// checkpoints ("backbone.model.<DINOv2 name>", "aggregator.<name>").
//
// Reference: serizba/salad models/backbones/dinov2.py (DINOv2 with the final
// norm, class token returned too) and models/aggregators/salad.py (SALAD,
// Sinkhorn with 3 iterations, dustbin, reg 1), run as the MAGiSt3R
// SaladWrapper does (magist3r/backbones.py): bilinear resize with antialias
// to 322x322, ImageNet mean and std, descriptor L2-normalised again.
// Dropout (0.3 in the MLPs) is the identity at inference.
#pragma once

#include <torch/torch.h>

#include "magist3r/nn/salad/salad_config.h"
#include "magist3r/nn/vggt/dinov2.h"
#include "magist3r/nn/vggt/layers.h"

namespace magist3r::salad {

// The reference's DINOv2 wrapper: its only parameters are those of `model`.
class SaladBackboneImpl : public torch::nn::Module {
 public:
  SaladBackboneImpl(const SaladConfig& c, const torch::TensorOptions& opts);
  vggt::DinoV2 model{nullptr};
};
TORCH_MODULE(SaladBackbone);

// nn.Sequential(Conv2d(d, hidden, 1), Dropout, ReLU, Conv2d(hidden, out, 1)):
// parameters "0.*" and "3.*".
class PointwiseMlpImpl : public torch::nn::Module {
 public:
  PointwiseMlpImpl(int64_t in, int64_t hidden, int64_t out, const torch::TensorOptions& opts);
  torch::Tensor forward(const torch::Tensor& x);  // [B, in, H, W] -> [B, out, H, W]
  vggt::Conv2d first{nullptr}, last{nullptr};
};
TORCH_MODULE(PointwiseMlp);

// nn.Sequential(Linear(d, hidden), ReLU, Linear(hidden, g)): "0.*", "2.*".
class TokenMlpImpl : public torch::nn::Module {
 public:
  TokenMlpImpl(int64_t in, int64_t hidden, int64_t out, const torch::TensorOptions& opts);
  torch::Tensor forward(const torch::Tensor& x);
  vggt::Linear first{nullptr}, last{nullptr};
};
TORCH_MODULE(TokenMlp);

// Log-domain Sinkhorn of the reference (get_matching_probs with num_iters 3,
// reg 1): scores [B, m, n] and the dustbin score -> log transport plan
// [B, m + 1, n] (the dustbin row last), shifted by log(n + m).
torch::Tensor SinkhornLogPlan(const torch::Tensor& scores, const torch::Tensor& dustbin, int iterations);

class SaladAggregatorImpl : public torch::nn::Module {
 public:
  SaladAggregatorImpl(const SaladAggregatorSizes& s, const torch::TensorOptions& opts);
  // features [B, d, h, w], class token [B, d] -> descriptor [B, m*l + g]
  // (L2-normalised: [normalised token features, per-cluster normalised
  // aggregates flattened cluster-channel-major]).
  torch::Tensor forward(const torch::Tensor& features, const torch::Tensor& token);
  TokenMlp token_features{nullptr};
  PointwiseMlp cluster_features{nullptr}, score{nullptr};
  torch::Tensor dust_bin;
  SaladAggregatorSizes sizes;
};
TORCH_MODULE(SaladAggregator);

struct SaladOutput {
  torch::Tensor descriptor;    // [N, D], unit norm
  torch::Tensor patch_tokens;  // [N, h*w, C] (backbone, after the final norm)
  torch::Tensor cls_token;     // [N, C]
  int64_t grid_h = 0, grid_w = 0;
  torch::Tensor pre_tail;      // [N, 1 + h*w, C] entering the backbone block capture_before_block
};

class SaladModelImpl : public torch::nn::Module {
 public:
  SaladModelImpl(const SaladConfig& c, const SaladAggregatorSizes& s, const torch::TensorOptions& opts);
  // Images [N, 3, H, W] in [0, 1], any size -> resized to resolution and normalised.
  torch::Tensor Preprocess(const torch::Tensor& images) const;
  // Normalised images [N, 3, H, W] (H, W multiples of the patch size).
  // `capture_before_block` >= 0: SaladOutput::pre_tail is kept.
  SaladOutput ForwardNormalized(const torch::Tensor& x, int64_t attention_chunk_bytes = 256LL << 20,
                                int capture_before_block = -1);
  SaladOutput forward(const torch::Tensor& images, int capture_before_block = -1) {
    return ForwardNormalized(Preprocess(images), 256LL << 20, capture_before_block);
  }

  SaladBackbone backbone{nullptr};
  SaladAggregator aggregator{nullptr};
  SaladConfig config;
};
TORCH_MODULE(SaladModel);

}  // namespace magist3r::salad
