// The VGGT-Omega network (torch; internal to src/magist3r/nn). Reference:
// facebookresearch/vggt-omega (vggt_omega/models). Parameter and buffer names
// are the released state_dict names ("aggregator.patch_embed.blocks.0.attn.qkv.bias_mask",
// "aggregator.rope_embed.periods", ...): the persistent buffers (the K-masked
// qkv bias masks and the RoPE periods) are part of the state_dict and are
// loaded from the checkpoint like parameters. Inference only, one sequence of
// S frames at a time (batch size 1). The text-alignment head is not ported
// (VGGTOmega() builds none; the released checkpoint holds none).
#pragma once

#include <map>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include <torch/torch.h>

#include "magist3r/io/safetensors.h"
#include "magist3r/nn/vggt/layers.h"
#include "magist3r/nn/vggt_omega/vggt_omega_config.h"

namespace magist3r::vggt_omega {

using vggt::Conv2d;
using vggt::ConvTranspose2d;
using vggt::LayerNorm;
using vggt::LayerScale;
using vggt::Linear;

// nn.Linear, or LinearKMaskedBias (bias * bias_mask, bias_mask a persistent buffer).
class QkvLinearImpl : public torch::nn::Module {
 public:
  QkvLinearImpl(int64_t in, int64_t out, bool bias, bool masked, const torch::TensorOptions& opts);
  torch::Tensor forward(const torch::Tensor& x);
  torch::Tensor weight, bias, bias_mask;
};
TORCH_MODULE(QkvLinear);

// LayerNorm (eps) or RMSNorm (x * rsqrt(mean(x^2) + 1e-5) * weight, in float32).
class NormImpl : public torch::nn::Module {
 public:
  NormImpl(const std::string& kind, int64_t dim, const torch::TensorOptions& opts);
  torch::Tensor forward(const torch::Tensor& x);
  torch::Tensor weight, bias;
  bool rms = false;
  double eps = 1e-5;
  int64_t dim;
};
TORCH_MODULE(Norm);

class MlpImpl : public torch::nn::Module {
 public:
  MlpImpl(int64_t dim, int64_t hidden, bool bias, const torch::TensorOptions& opts);
  torch::Tensor forward(const torch::Tensor& x);
  Linear fc1{nullptr}, fc2{nullptr};
};
TORCH_MODULE(Mlp);

// RoPE sin/cos tables [HW, head_dim] for the patch tokens (the prefix tokens
// before them are not rotated).
struct Rope {
  torch::Tensor sin, cos;
  bool defined() const { return sin.defined(); }
};

struct BlockOptions {
  int64_t dim = 0, num_heads = 0;
  double ffn_ratio = 4.0;
  bool qkv_bias = true, proj_bias = true, ffn_bias = true;
  bool layer_scale = true;
  bool qk_norm = false;
  bool mask_k_bias = true;
  std::string norm = "layernormbf16";  // nn.LayerNorm default eps 1e-5
};

// SelfAttention of the reference: qkv, optional LayerNorm on q/k per head,
// RoPE on the patch tokens, softmax(q k^T / sqrt(d)) v, proj.
class AttentionImpl : public torch::nn::Module {
 public:
  AttentionImpl(const BlockOptions& o, const torch::TensorOptions& opts);
  torch::Tensor forward(const torch::Tensor& x, const Rope& rope, int64_t chunk_bytes);
  QkvLinear qkv{nullptr};
  LayerNorm q_norm{nullptr}, k_norm{nullptr};
  Linear proj{nullptr};
  int64_t num_heads, head_dim;
};
TORCH_MODULE(Attention);

// SelfAttentionBlock: x += ls1(attn(norm1(x))); x += ls2(mlp(norm2(x))).
class BlockImpl : public torch::nn::Module {
 public:
  BlockImpl(const BlockOptions& o, const torch::TensorOptions& opts);
  torch::Tensor forward(const torch::Tensor& x, const Rope& rope, int64_t chunk_bytes);
  Norm norm1{nullptr}, norm2{nullptr};
  Attention attn{nullptr};
  LayerScale ls1{nullptr}, ls2{nullptr};
  Mlp mlp{nullptr};
};
TORCH_MODULE(Block);

// RopePositionEmbedding: the `periods` buffer [head_dim / 4] (from the
// checkpoint), coordinates normalised by "min", "max" or "separate".
class RopeEmbedImpl : public torch::nn::Module {
 public:
  RopeEmbedImpl(int64_t embed_dim, int64_t num_heads, std::string normalize_coords,
                const torch::TensorOptions& opts);
  Rope forward(int64_t h, int64_t w);
  // The periods as the reference initialises them (for random weights).
  void InitPeriods(std::optional<double> base, std::optional<double> min_period, std::optional<double> max_period);
  torch::Tensor periods;
  int64_t head_dim;
  std::string normalize_coords;
};
TORCH_MODULE(RopeEmbed);

// DinoVisionTransformer of vggt_omega (DINOv3 style): conv patch embedding,
// cls + storage tokens, RoPE blocks, final norm. Returns x_norm_patchtokens.
class PatchEmbedImpl : public torch::nn::Module {
 public:
  PatchEmbedImpl(const VggtOmegaConfig& c, const torch::TensorOptions& opts);
  torch::Tensor forward(const torch::Tensor& images, int64_t chunk_bytes);
  std::shared_ptr<torch::nn::Module> patch_embed;  // holds proj
  Conv2d proj{nullptr};
  torch::Tensor cls_token, storage_tokens, mask_token;
  RopeEmbed rope_embed{nullptr};
  torch::nn::ModuleList blocks{nullptr};
  std::vector<Block> block_list;
  Norm norm{nullptr}, cls_norm{nullptr}, local_cls_norm{nullptr};
};
TORCH_MODULE(PatchEmbed);

// Alternating frame / inter-frame ("global" or "register") attention.
class AggregatorImpl : public torch::nn::Module {
 public:
  AggregatorImpl(const VggtOmegaConfig& c, const torch::TensorOptions& opts);
  // images [S, 3, H, W] in [0, 1]. Returns, for every cached block index,
  // cat(frame tokens, inter-frame tokens) [S, P, 2C]. `windows` > 1: the
  // frames are that many windows of S / windows frames one after the other,
  // each attending only to its own (the reference's batch axis B).
  // `capture_before` >= 0: *captured = the tokens [S, P, C] that enter
  // block `capture_before` (the state ForwardTail starts from).
  std::map<int, torch::Tensor> forward(const torch::Tensor& images, int64_t chunk_bytes, int64_t windows = 1,
                                       int capture_before = -1, torch::Tensor* captured = nullptr);
  // Blocks first..depth-1 on the tokens that enter block `first` ([S, P, C],
  // one window, a grid_h x grid_w patch grid): the last layer, cat(frame
  // tokens, inter-frame tokens) [S, P, 2C], as forward's last cached layer.
  // Differentiable (training the last blocks, nn/magma/magma_trainer.h).
  torch::Tensor ForwardTail(const torch::Tensor& tokens, int64_t grid_h, int64_t grid_w, int first,
                            int64_t chunk_bytes);

  PatchEmbed patch_embed{nullptr};
  RopeEmbed rope_embed{nullptr};
  torch::nn::ModuleList frame_blocks{nullptr}, inter_frame_blocks{nullptr};
  std::vector<Block> frame_list, inter_list;
  torch::Tensor camera_token, register_token;

 private:
  // Normalised images -> camera, register and patch tokens [S, P, C].
  torch::Tensor Embed(const torch::Tensor& images, int64_t chunk_bytes, int64_t windows);
  // Blocks [first, last); the cached layers (and the last run) into *cached.
  torch::Tensor RunBlocks(torch::Tensor tokens, int64_t grid_h, int64_t grid_w, int first, int last,
                          int64_t chunk_bytes, int64_t windows, std::map<int, torch::Tensor>* cached,
                          int capture_before = -1, torch::Tensor* captured = nullptr);
  VggtOmegaConfig config_;
  std::vector<bool> register_only_;
};
TORCH_MODULE(Aggregator);

class CameraHeadImpl : public torch::nn::Module {
 public:
  CameraHeadImpl(int64_t dim_in, const torch::TensorOptions& opts);
  // final [S, P, 2C] -> pose encoding [S, 9] (T, quaternion xyzw, fov_h, fov_w);
  // `windows` as in Aggregator::forward.
  torch::Tensor forward(const torch::Tensor& final_tokens, int64_t patch_token_start, int64_t chunk_bytes,
                        int64_t windows = 1);
  LayerNorm token_norm{nullptr}, trunk_norm{nullptr};
  torch::nn::ModuleList trunk{nullptr}, camera_branch{nullptr};
  std::vector<Block> trunk_list;
  Linear branch0{nullptr}, branch2{nullptr};
};
TORCH_MODULE(CameraHead);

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
  torch::Tensor forward(const torch::Tensor& x, const torch::Tensor& residual, int64_t h, int64_t w);
  Conv2d out_conv{nullptr};
  ResidualConvUnit resConfUnit1{nullptr}, resConfUnit2{nullptr};
};
TORCH_MODULE(FeatureFusionBlock);

class DenseHeadImpl : public torch::nn::Module {
 public:
  DenseHeadImpl(const VggtOmegaConfig& c, const torch::TensorOptions& opts);
  // (depth [S, H, W, 1], depth_conf [S, H, W]), `frames_chunk_size` frames at a time.
  std::pair<torch::Tensor, torch::Tensor> forward(const std::map<int, torch::Tensor>& layers,
                                                  int64_t patch_token_start, int64_t h, int64_t w,
                                                  int64_t frames_chunk_size);
  LayerNorm norm{nullptr};
  torch::nn::ModuleList projects{nullptr}, resize_layers{nullptr};
  std::shared_ptr<torch::nn::Module> scratch;
  std::vector<Conv2d> project_list;
  ConvTranspose2d resize0{nullptr}, resize1{nullptr};
  Conv2d resize3{nullptr};
  std::vector<Conv2d> layer_rn;
  std::vector<FeatureFusionBlock> refinenet;
  Conv2d proj{nullptr}, proj_conf{nullptr};

 private:
  std::pair<torch::Tensor, torch::Tensor> ForwardChunk(const std::map<int, torch::Tensor>& layers,
                                                       int64_t patch_token_start, int64_t s0, int64_t s1,
                                                       int64_t h, int64_t w);
  std::vector<int> layer_idx_;
  int64_t patch_size_;
};
TORCH_MODULE(DenseHead);

struct ForwardOptions {
  // Keep every cached aggregator layer in Output::layers (parity checks).
  bool keep_layers = false;
  int64_t frames_chunk_size = 8;  // the reference's DenseHead default
  int64_t attention_chunk_bytes = 256LL << 20;
  // The aggregator under bf16 autocast, heads in float32, as the reference's
  // VGGTOmega.forward runs on CUDA (bf16 where the GPU has it). On the CPU
  // the reference runs in float32; cpu_bf16_autocast is for checking the bf16
  // path against the reference run under CPU autocast.
  bool cuda_bf16_autocast = true;
  bool cpu_bf16_autocast = false;
  // The input holds this many windows of equal length, one after the other
  // (the reference's batch axis B): one forward pass for several agents'
  // windows, each window attending only to its own frames.
  int64_t windows = 1;
  // >= 0: Output::pre_tail holds the tokens that enter this aggregator block.
  int capture_before_block = -1;
};

struct Output {
  torch::Tensor pose_enc;                    // [S, 9]
  torch::Tensor depth;                       // [S, H, W, 1]
  torch::Tensor depth_conf;                  // [S, H, W]
  torch::Tensor camera_and_register_tokens;  // [S, 1 + R, 2C] final layer
  torch::Tensor patch_tokens;                // [S, h*w, 2C] final layer
  torch::Tensor extrinsic;                   // [S, 3, 4] cam_from_world
  torch::Tensor intrinsic;                   // [S, 3, 3]
  std::map<int, torch::Tensor> layers;       // with keep_layers
  torch::Tensor pre_tail;  // [S, P, C] float32, with capture_before_block
};

class VggtOmegaModelImpl : public torch::nn::Module {
 public:
  VggtOmegaModelImpl(const VggtOmegaConfig& config, const torch::TensorOptions& opts);
  // images [S, 3, H, W] in [0, 1]; H and W multiples of the patch size.
  Output forward(const torch::Tensor& images, const ForwardOptions& options);
  const VggtOmegaConfig& config() const { return config_; }

  Aggregator aggregator{nullptr};
  CameraHead camera_head{nullptr};
  DenseHead dense_head{nullptr};

 private:
  VggtOmegaConfig config_;
};
TORCH_MODULE(VggtOmegaModel);

// (name, shape) of every state_dict entry: parameters, then persistent buffers.
std::vector<std::pair<std::string, std::vector<int64_t>>> StateDictShapes(const torch::nn::Module& module);

// "" when the file holds "aggregator.camera_token"; "w." for a parity-vector
// file; throws naming the file and WeightsHelp() otherwise.
std::string DetectWeightPrefix(const SafetensorsFile& file);

// Strict: copies every parameter and buffer from `file` (tensor `prefix` +
// name); throws magist3r::Error listing the missing, mis-shaped and
// unexpected tensors, with where to get and how to convert the checkpoint.
// text_alignment_head.* tensors are ignored (not ported).
void LoadWeights(torch::nn::Module& module, const SafetensorsFile& file, const std::string& prefix);

// Deterministic random weights (benchmarks): N(0, 0.02) weights, zero
// biases, unit norms, 0.01 layer scales, the reference's bias masks and periods.
void RandomizeWeights(VggtOmegaModelImpl& model, uint64_t seed);

// The K-masked qkv biases' masks as the reference's init_weights_vit fills
// them (ones, zeros on the key third), in every module under `module`.
void InitBiasMasks(torch::nn::Module& module);

// Where to get the released checkpoint and how to convert it.
std::string WeightsHelp();

}  // namespace magist3r::vggt_omega
