// The DINOv2-with-registers ViT used as VGGT's patch embedding (reference:
// vggt/layers/vision_transformer.py, interpolate_antialias=True,
// interpolate_offset=0, init_values=1.0, LayerNorm eps 1e-6).
#pragma once

#include <vector>

#include <torch/torch.h>

#include "magist3r/nn/vggt/layers.h"

namespace magist3r::vggt {

class PatchEmbedConvImpl : public torch::nn::Module {
 public:
  PatchEmbedConvImpl(int64_t patch, int64_t dim, const torch::TensorOptions& opts);
  // [B, 3, H, W] -> [B, H/p * W/p, C]
  torch::Tensor forward(const torch::Tensor& images);
  Conv2d proj{nullptr};
};
TORCH_MODULE(PatchEmbedConv);

class DinoV2Impl : public torch::nn::Module {
 public:
  DinoV2Impl(int64_t img_size, int64_t patch_size, int64_t dim, int64_t depth, int64_t num_heads,
             double mlp_ratio, int64_t num_register_tokens, const torch::TensorOptions& opts);
  // Normalised images [B, 3, H, W] -> normalised patch tokens [B, H/p * W/p, C]
  // (x_norm_patchtokens of the reference).
  torch::Tensor forward(const torch::Tensor& images, const AttentionContext& ctx);
  // The position embedding for an h x w patch grid: [1, 1 + h*w, C]
  // (bicubic with antialias unless the grid is the nominal square one).
  torch::Tensor InterpolatePosEmbed(int64_t grid_h, int64_t grid_w);

  torch::Tensor cls_token, pos_embed, register_tokens, mask_token;
  PatchEmbedConv patch_embed{nullptr};
  torch::nn::ModuleList blocks{nullptr};
  std::vector<Block> block_list;
  LayerNorm norm{nullptr};
  int64_t patch_size, num_register_tokens;
};
TORCH_MODULE(DinoV2);

}  // namespace magist3r::vggt
