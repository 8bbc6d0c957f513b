// VGGT camera head (reference: vggt/heads/camera_head.py): the camera tokens of
// the last aggregator layer, refined iteratively by a transformer trunk with
// adaptive-LayerNorm modulation from the previous pose encoding.
#pragma once

#include <vector>

#include <torch/torch.h>

#include "magist3r/nn/vggt/layers.h"
#include "magist3r/nn/vggt/vggt_config.h"

namespace magist3r::vggt {

class CameraHeadImpl : public torch::nn::Module {
 public:
  CameraHeadImpl(const VggtConfig& config, const torch::TensorOptions& opts);
  // last_layer_tokens [S, P, 2C] -> the activated pose encodings [S, 9] of every
  // iteration (translation, quaternion xyzw, field of view y/x).
  std::vector<torch::Tensor> forward(const torch::Tensor& last_layer_tokens, int num_iterations);

  torch::nn::ModuleList trunk{nullptr};
  std::vector<Block> trunk_list;
  LayerNorm token_norm{nullptr}, trunk_norm{nullptr}, adaln_norm{nullptr};
  torch::Tensor empty_pose_tokens;
  Linear embed_pose{nullptr};
  torch::nn::ModuleList poseLN_modulation{nullptr};  // [SiLU, Linear]
  Linear modulation_linear{nullptr};
  Mlp pose_branch{nullptr};
};
TORCH_MODULE(CameraHead);

}  // namespace magist3r::vggt
