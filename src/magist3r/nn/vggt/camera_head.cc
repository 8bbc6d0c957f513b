#include "magist3r/nn/vggt/camera_head.h"

namespace magist3r::vggt {

CameraHeadImpl::CameraHeadImpl(const VggtConfig& c, const torch::TensorOptions& opts) {
  const int64_t dim = 2 * c.embed_dim;
  constexpr int64_t kTargetDim = 9;
  trunk = register_module("trunk", torch::nn::ModuleList());
  for (int i = 0; i < c.camera_trunk_depth; ++i) {
    Block block(dim, c.camera_num_heads, c.mlp_ratio, /*qk_norm=*/false, 1e-5, opts);
    trunk->push_back(block);
    trunk_list.push_back(block);
  }
  token_norm = register_module("token_norm", LayerNorm(dim, 1e-5, true, opts));
  trunk_norm = register_module("trunk_norm", LayerNorm(dim, 1e-5, true, opts));
  empty_pose_tokens = register_parameter("empty_pose_tokens", EmptyParam({1, 1, kTargetDim}, opts), false);
  embed_pose = register_module("embed_pose", Linear(kTargetDim, dim, true, opts));
  // nn.Sequential(nn.SiLU(), nn.Linear(dim, 3 * dim)) in the reference: the Linear is child "1".
  poseLN_modulation = register_module("poseLN_modulation", torch::nn::ModuleList());
  modulation_linear = Linear(dim, 3 * dim, true, opts);
  poseLN_modulation->push_back(torch::nn::SiLU());
  poseLN_modulation->push_back(modulation_linear);
  adaln_norm = register_module("adaln_norm", LayerNorm(dim, 1e-6, /*affine=*/false, opts));
  pose_branch = register_module("pose_branch", Mlp(dim, dim / 2, kTargetDim, opts));
}

std::vector<torch::Tensor> CameraHeadImpl::forward(const torch::Tensor& last_layer_tokens,
                                                   int num_iterations) {
  const int64_t s = last_layer_tokens.size(0);
  // (1, S, 2C): attention of the trunk runs across the frames.
  torch::Tensor pose_tokens = token_norm(last_layer_tokens.select(1, 0).unsqueeze(0));
  torch::Tensor pred;  // accumulated, before activation
  std::vector<torch::Tensor> out;
  AttentionContext ctx;
  for (int it = 0; it < num_iterations; ++it) {
    torch::Tensor module_input =
        pred.defined() ? embed_pose(pred) : embed_pose(empty_pose_tokens.expand({1, s, -1}));
    torch::Tensor mod = modulation_linear(torch::silu(module_input));
    std::vector<torch::Tensor> parts = mod.chunk(3, -1);
    const torch::Tensor& shift = parts[0];
    const torch::Tensor& scale = parts[1];
    const torch::Tensor& gate = parts[2];
    torch::Tensor x = gate * (adaln_norm(pose_tokens) * (1 + scale) + shift);
    x = x + pose_tokens;
    for (auto& block : trunk_list) x = block(x, ctx);
    torch::Tensor delta = pose_branch(trunk_norm(x));
    pred = pred.defined() ? pred + delta : delta;
    // Activations: translation and quaternion linear, field of view ReLU.
    torch::Tensor activated =
        torch::cat({pred.narrow(-1, 0, 7), torch::relu(pred.narrow(-1, 7, 2))}, -1);
    out.push_back(activated.squeeze(0));
  }
  return out;
}

}  // namespace magist3r::vggt
