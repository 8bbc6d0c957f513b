// The VGGT aggregator (reference: vggt/models/aggregator.py): DINOv2 patch
// tokens plus a camera token and register tokens per frame (the first frame has
// its own), then alternating frame-wise and global attention blocks with
// qk-norm and 2D RoPE.
#pragma once

#include <map>
#include <vector>

#include <torch/torch.h>

#include "magist3r/nn/vggt/dinov2.h"
#include "magist3r/nn/vggt/layers.h"
#include "magist3r/nn/vggt/vggt_config.h"

namespace magist3r::vggt {

class AggregatorImpl : public torch::nn::Module {
 public:
  AggregatorImpl(const VggtConfig& config, const torch::TensorOptions& opts);
  // images [S, 3, H, W] in [0, 1] (one sequence). Returns the concatenated
  // frame/global tokens [S, P, 2C] of the blocks in `keep_layers` (others are
  // dropped as soon as they are computed).
  std::map<int, torch::Tensor> forward(const torch::Tensor& images, const std::vector<int>& keep_layers,
                                       int64_t attention_chunk_bytes);
  int64_t patch_start_idx() const { return 1 + num_register_tokens_; }

  torch::Tensor camera_token, register_token;
  DinoV2 patch_embed{nullptr};
  torch::nn::ModuleList frame_blocks{nullptr}, global_blocks{nullptr};
  std::vector<Block> frame_list, global_list;

 private:
  int64_t patch_size_, num_register_tokens_;
  double rope_freq_;
  int64_t num_heads_, embed_dim_;
};
TORCH_MODULE(Aggregator);

}  // namespace magist3r::vggt
