#include "magist3r/nn/vggt/dinov2.h"

#include <cmath>

#include "magist3r/util/check.h"

namespace magist3r::vggt {

PatchEmbedConvImpl::PatchEmbedConvImpl(int64_t patch, int64_t dim, const torch::TensorOptions& opts) {
  proj = register_module("proj", Conv2d(3, dim, patch, patch, 0, true, opts));
}

torch::Tensor PatchEmbedConvImpl::forward(const torch::Tensor& images) {
  return proj(images).flatten(2).transpose(1, 2);
}

DinoV2Impl::DinoV2Impl(int64_t img_size, int64_t patch, int64_t dim, int64_t depth, int64_t num_heads,
                       double mlp_ratio, int64_t num_registers, const torch::TensorOptions& opts)
    : patch_size(patch), num_register_tokens(num_registers) {
  const int64_t grid = img_size / patch;
  cls_token = register_parameter("cls_token", EmptyParam({1, 1, dim}, opts), false);
  pos_embed = register_parameter("pos_embed", EmptyParam({1, grid * grid + 1, dim}, opts), false);
  if (num_registers > 0)
    register_tokens = register_parameter("register_tokens", EmptyParam({1, num_registers, dim}, opts), false);
  mask_token = register_parameter("mask_token", EmptyParam({1, dim}, opts), false);
  patch_embed = register_module("patch_embed", PatchEmbedConv(patch, dim, opts));
  blocks = register_module("blocks", torch::nn::ModuleList());
  for (int64_t i = 0; i < depth; ++i) {
    // DINOv2 blocks: LayerNorm eps 1e-6, no qk-norm, no RoPE.
    Block block(dim, num_heads, mlp_ratio, /*qk_norm=*/false, 1e-6, opts);
    blocks->push_back(block);
    block_list.push_back(block);
  }
  norm = register_module("norm", LayerNorm(dim, 1e-6, true, opts));
}

torch::Tensor DinoV2Impl::InterpolatePosEmbed(int64_t grid_h, int64_t grid_w) {
  const int64_t n = pos_embed.size(1) - 1;
  const int64_t m = static_cast<int64_t>(std::llround(std::sqrt(static_cast<double>(n))));
  MAGIST3R_CHECK(m * m == n, "position embedding is not square");
  if (grid_h == m && grid_w == m) return pos_embed;
  const int64_t dim = pos_embed.size(2);
  torch::Tensor pe = pos_embed.to(torch::kFloat32);
  torch::Tensor cls = pe.narrow(1, 0, 1);
  torch::Tensor patch = pe.narrow(1, 1, n).reshape({1, m, m, dim}).permute({0, 3, 1, 2});
  if (interpolate_offset != 0.0) {
    // F.interpolate(scale_factor=(sy, sx)): the output size is floor(M * s),
    // and the kernel maps coordinates by 1 / s rather than M / size.
    const double sy = (static_cast<double>(grid_h) + interpolate_offset) / static_cast<double>(m);
    const double sx = (static_cast<double>(grid_w) + interpolate_offset) / static_cast<double>(m);
    const int64_t out_h = static_cast<int64_t>(std::floor(static_cast<double>(m) * sy));
    const int64_t out_w = static_cast<int64_t>(std::floor(static_cast<double>(m) * sx));
    MAGIST3R_CHECK(out_h == grid_h && out_w == grid_w, "position-embedding interpolation gave ", out_h, "x", out_w,
                   " for a ", grid_h, "x", grid_w, " grid");
    patch = interpolate_antialias
                ? at::_upsample_bicubic2d_aa(patch, {grid_h, grid_w}, /*align_corners=*/false, sy, sx)
                : at::upsample_bicubic2d(patch, {grid_h, grid_w}, /*align_corners=*/false, sy, sx);
  } else {
    // F.interpolate(mode="bicubic", size=(h, w)), align_corners=False.
    patch = interpolate_antialias
                ? at::_upsample_bicubic2d_aa(patch, {grid_h, grid_w}, false, c10::nullopt, c10::nullopt)
                : at::upsample_bicubic2d(patch, {grid_h, grid_w}, false, c10::nullopt, c10::nullopt);
  }
  patch = patch.permute({0, 2, 3, 1}).reshape({1, grid_h * grid_w, dim});
  return torch::cat({cls, patch}, 1).to(pos_embed.scalar_type());
}

torch::Tensor DinoV2Impl::forward(const torch::Tensor& images, const AttentionContext& ctx) {
  torch::Tensor x = ForwardTokens(images, ctx);
  return x.narrow(1, 1 + num_register_tokens, x.size(1) - 1 - num_register_tokens);
}

torch::Tensor DinoV2Impl::ForwardTokens(const torch::Tensor& images, const AttentionContext& ctx, int capture_before,
                                        torch::Tensor* captured) {
  const int64_t b = images.size(0);
  const int64_t gh = images.size(2) / patch_size, gw = images.size(3) / patch_size;
  torch::Tensor x = patch_embed(images);
  x = torch::cat({cls_token.expand({b, -1, -1}), x}, 1);
  x = x + InterpolatePosEmbed(gh, gw);
  if (num_register_tokens > 0) {
    x = torch::cat({x.narrow(1, 0, 1), register_tokens.expand({b, -1, -1}), x.narrow(1, 1, x.size(1) - 1)}, 1);
  }
  AttentionContext plain = ctx;
  plain.rope = nullptr;
  for (std::size_t i = 0; i < block_list.size(); ++i) {
    if (static_cast<int>(i) == capture_before && captured) *captured = x;
    x = block_list[i](x, plain);
  }
  return norm(x);
}

torch::Tensor DinoV2Impl::ForwardTail(const torch::Tensor& tokens, const AttentionContext& ctx, int first) {
  MAGIST3R_REQUIRE(first >= 0 && first <= static_cast<int>(block_list.size()), "DINOv2: block ", first, " of ",
                   block_list.size());
  AttentionContext plain = ctx;
  plain.rope = nullptr;
  torch::Tensor x = tokens;
  for (std::size_t i = first; i < block_list.size(); ++i) x = block_list[i](x, plain);
  return norm(x);
}

}  // namespace magist3r::vggt
