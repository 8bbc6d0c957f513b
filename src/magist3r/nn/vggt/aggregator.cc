#include "magist3r/nn/vggt/aggregator.h"

#include <algorithm>

#include "magist3r/util/check.h"

namespace magist3r::vggt {
namespace {

// (1, 2, X, C) -> (S, X, C): entry 0 for the first frame, entry 1 for the rest.
torch::Tensor FirstAndOthers(const torch::Tensor& token, int64_t s) {
  torch::Tensor first = token.select(1, 0);  // (1, X, C)
  if (s == 1) return first;
  torch::Tensor others = token.select(1, 1).expand({s - 1, token.size(2), token.size(3)});
  return torch::cat({first, others}, 0);
}

}  // namespace

AggregatorImpl::AggregatorImpl(const VggtConfig& c, const torch::TensorOptions& opts)
    : patch_size_(c.patch_size),
      num_register_tokens_(c.num_register_tokens),
      rope_freq_(c.rope_freq),
      num_heads_(c.num_heads),
      embed_dim_(c.embed_dim) {
  const int64_t dim = c.embed_dim;
  camera_token = register_parameter("camera_token", EmptyParam({1, 2, 1, dim}, opts), false);
  register_token =
      register_parameter("register_token", EmptyParam({1, 2, c.num_register_tokens, dim}, opts), false);
  patch_embed = register_module(
      "patch_embed", DinoV2(c.img_size, c.patch_size, dim, c.patch_embed_depth, c.patch_embed_num_heads,
                            c.mlp_ratio, c.num_register_tokens, opts));
  frame_blocks = register_module("frame_blocks", torch::nn::ModuleList());
  global_blocks = register_module("global_blocks", torch::nn::ModuleList());
  for (int i = 0; i < c.depth; ++i) {
    Block f(dim, c.num_heads, c.mlp_ratio, c.qk_norm, 1e-5, opts);
    Block g(dim, c.num_heads, c.mlp_ratio, c.qk_norm, 1e-5, opts);
    frame_blocks->push_back(f);
    global_blocks->push_back(g);
    frame_list.push_back(f);
    global_list.push_back(g);
  }
}

std::map<int, torch::Tensor> AggregatorImpl::forward(const torch::Tensor& images_in,
                                                      const std::vector<int>& keep_layers,
                                                      int64_t attention_chunk_bytes) {
  MAGIST3R_CHECK(images_in.dim() == 4 && images_in.size(1) == 3, "images must be [S, 3, H, W]");
  const int64_t s = images_in.size(0), h = images_in.size(2), w = images_in.size(3);
  const auto dev = images_in.device();
  const auto f32 = torch::TensorOptions().dtype(torch::kFloat32).device(dev);
  const torch::Tensor mean = torch::tensor({0.485f, 0.456f, 0.406f}, f32).view({1, 3, 1, 1});
  const torch::Tensor std = torch::tensor({0.229f, 0.224f, 0.225f}, f32).view({1, 3, 1, 1});
  torch::Tensor images = (images_in.to(torch::kFloat32) - mean) / std;

  AttentionContext ctx;
  ctx.chunk_bytes = attention_chunk_bytes;
  torch::Tensor patch_tokens = patch_embed(images, ctx);  // (S, hw, C)
  const int64_t c = patch_tokens.size(2);

  torch::Tensor tokens = torch::cat({FirstAndOthers(camera_token, s).to(patch_tokens.dtype()),
                                     FirstAndOthers(register_token, s).to(patch_tokens.dtype()),
                                     patch_tokens},
                                    1);
  patch_tokens = torch::Tensor();
  const int64_t p = tokens.size(1);

  // Patch positions (y, x) shifted by one; the special tokens sit at 0.
  RopeTables frame_rope, global_rope;
  if (rope_freq_ > 0) {
    const int64_t gh = h / patch_size_, gw = w / patch_size_;
    const auto i64 = torch::TensorOptions().dtype(torch::kInt64).device(dev);
    torch::Tensor ys = torch::arange(gh, i64).view({gh, 1}).expand({gh, gw}).reshape({-1});
    torch::Tensor xs = torch::arange(gw, i64).view({1, gw}).expand({gh, gw}).reshape({-1});
    torch::Tensor pos = torch::stack({ys, xs}, -1) + 1;  // (hw, 2)
    pos = torch::cat({torch::zeros({patch_start_idx(), 2}, i64), pos}, 0);
    pos = pos.unsqueeze(0).expand({s, p, 2}).contiguous();
    // Tables in the attention dtype (float32 here; under autocast the
    // reference computes them in the dtype of q, which autocast keeps float32
    // after the LayerNorm).
    frame_rope = MakeRopeTables(pos, embed_dim_ / num_heads_, rope_freq_, torch::kFloat32, std::max(gh, gw) + 1);
    global_rope = frame_rope.Reshaped(1, s * p);
  }

  std::map<int, torch::Tensor> out;
  const int last = *std::max_element(keep_layers.begin(), keep_layers.end());
  for (int i = 0; i <= last; ++i) {
    AttentionContext fctx = ctx, gctx = ctx;
    if (frame_rope.defined()) {
      fctx.rope = &frame_rope;
      gctx.rope = &global_rope;
    }
    tokens = frame_list[i](tokens.view({s, p, c}), fctx);
    torch::Tensor frame_out = tokens;
    tokens = global_list[i](tokens.view({1, s * p, c}), gctx);
    if (std::find(keep_layers.begin(), keep_layers.end(), i) != keep_layers.end()) {
      out[i] = torch::cat({frame_out.view({s, p, c}), tokens.view({s, p, c})}, -1);
    }
  }
  return out;
}

}  // namespace magist3r::vggt
