// VGGT DPT head (reference: vggt/heads/dpt_head.py): four aggregator layers
// reassembled at 4x, 2x, 1x and 1/2x the patch grid, fused by RefineNet-style
// blocks, upsampled to the image size, then activated. Depth head: output_dim
// 2, "exp" / "expp1"; point head: output_dim 4, "inv_log" / "expp1".
#pragma once

#include <map>
#include <vector>

#include <torch/torch.h>

#include "magist3r/nn/vggt/layers.h"
#include "magist3r/nn/vggt/vggt_config.h"

namespace magist3r::vggt {

class ResidualConvUnitImpl : public torch::nn::Module {
 public:
  ResidualConvUnitImpl(int64_t features, const torch::TensorOptions& opts);
  torch::Tensor forward(const torch::Tensor& x);
  Conv2d conv1{nullptr}, conv2{nullptr};
};
TORCH_MODULE(ResidualConvUnit);

class FeatureFusionBlockImpl : public torch::nn::Module {
 public:
  FeatureFusionBlockImpl(int64_t features, bool has_residual, const torch::TensorOptions& opts);
  // x0 (+ residual unit of x1), residual unit, bilinear resize to `size`
  // (2x when empty), 1x1 conv.
  torch::Tensor forward(const torch::Tensor& x0, const torch::Tensor& x1, std::vector<int64_t> size);
  Conv2d out_conv{nullptr};
  ResidualConvUnit resConfUnit1{nullptr}, resConfUnit2{nullptr};
};
TORCH_MODULE(FeatureFusionBlock);

enum class DptActivation { kExp, kInvLog };

class DptHeadImpl : public torch::nn::Module {
 public:
  DptHeadImpl(const VggtConfig& config, int64_t output_dim, DptActivation activation,
              const torch::TensorOptions& opts);
  // layers: aggregator outputs [S, P, 2C] by layer index; image size h x w.
  // Returns (prediction [S, h, w, output_dim - 1], confidence [S, h, w]),
  // computing `frames_chunk_size` frames at a time.
  std::pair<torch::Tensor, torch::Tensor> forward(const std::map<int, torch::Tensor>& layers,
                                                  int64_t patch_start_idx, int64_t h, int64_t w,
                                                  int64_t frames_chunk_size);

  LayerNorm norm{nullptr};
  torch::nn::ModuleList projects{nullptr}, resize_layers{nullptr};
  std::shared_ptr<torch::nn::Module> scratch;
  std::vector<Conv2d> project_list;
  ConvTranspose2d resize0{nullptr}, resize1{nullptr};
  Conv2d resize3{nullptr};
  Conv2d layer_rn[4] = {Conv2d{nullptr}, Conv2d{nullptr}, Conv2d{nullptr}, Conv2d{nullptr}};
  FeatureFusionBlock refinenet[4] = {FeatureFusionBlock{nullptr}, FeatureFusionBlock{nullptr},
                                     FeatureFusionBlock{nullptr}, FeatureFusionBlock{nullptr}};
  Conv2d output_conv1{nullptr}, output_conv2_0{nullptr}, output_conv2_2{nullptr};

 private:
  std::pair<torch::Tensor, torch::Tensor> ForwardChunk(const std::map<int, torch::Tensor>& layers,
                                                       int64_t patch_start_idx, int64_t s0, int64_t s1,
                                                       int64_t h, int64_t w);
  std::vector<int> layer_idx_;
  int64_t patch_size_;
  DptActivation activation_;
};
TORCH_MODULE(DptHead);

// The DPT head's sinusoidal UV position embedding for a c x gh x gw map of an
// image with aspect ratio `aspect` = W / H, times 0.1: [1, c, gh, gw].
torch::Tensor DptPositionEmbedding(int64_t c, int64_t gh, int64_t gw, double aspect,
                                   const torch::TensorOptions& opts);

}  // namespace magist3r::vggt
