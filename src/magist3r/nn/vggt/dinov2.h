// The DINOv2 ViT (reference: DinoVisionTransformer, init_values=1.0,
// LayerNorm eps 1e-6), as VGGT's patch embedding (with registers,
// vggt/layers/vision_transformer.py: interpolate_antialias=True,
// interpolate_offset=0, the defaults here) and as SALAD's backbone
// (facebookresearch/dinov2's hub `dinov2_vitb14`: no registers,
// interpolate_antialias=False, interpolate_offset=0.1).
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
  // Every token after the final norm: [B, 1 + registers + H/p * W/p, C]
  // (class token first, then the registers, then the patches).
  // `capture_before` >= 0: *captured = the tokens that enter that block.
  torch::Tensor ForwardTokens(const torch::Tensor& images, const AttentionContext& ctx, int capture_before = -1,
                              torch::Tensor* captured = nullptr);
  // Blocks first.. and the final norm on the tokens that enter block `first`
  // (differentiable: training the last blocks).
  torch::Tensor ForwardTail(const torch::Tensor& tokens, const AttentionContext& ctx, int first);
  // The position embedding for an h x w patch grid: [1, 1 + h*w, C]. Bicubic,
  // with antialias if interpolate_antialias; to the size h x w
  // (interpolate_offset 0) or, as the reference's "historical kludge", by the
  // scale factors (h + offset) / M and (w + offset) / M of an M x M grid
  // (which the kernel then uses for its coordinates). No interpolation for
  // the nominal square grid.
  torch::Tensor InterpolatePosEmbed(int64_t grid_h, int64_t grid_w);

  bool interpolate_antialias = true;
  double interpolate_offset = 0.0;

  torch::Tensor cls_token, pos_embed, register_tokens, mask_token;
  PatchEmbedConv patch_embed{nullptr};
  torch::nn::ModuleList blocks{nullptr};
  std::vector<Block> block_list;
  LayerNorm norm{nullptr};
  int64_t patch_size, num_register_tokens;
};
TORCH_MODULE(DinoV2);

}  // namespace magist3r::vggt
