// MAGMA, the learned merger of MAGiSt3R (torch; internal to src/magist3r/nn).
// Reference: ZoranGong/magist3r at d28279d8 (magist3r/model.py, layers.py,
// decoder.py, fusion.py, pose_head.py, pos_embed/rope.py). Parameter names are
// the checkpoint's state_dict names ("mv_dec_blocks1.0.cross_attn.projq.weight",
// "fusion.cross_attn.attn.in_proj_weight", "pose_head.camera_head.trunk.0...");
// the checkpoint's `enc_blocks.*` are skipped as the reference's load_model does.
// Inference only, one merge (batch size 1) at a time.
//
// What the code does where the paper's text (section 3.2) reads otherwise;
// this port follows the code:
// - There is no image encoder at run time: the visual tokens are VGGT-Omega's
//   final patch tokens (resampled to the 14x14 grid) through an adapter, and
//   the checkpoint's patch_embed, enc_norm, decoder_embed and void_pe_token are
//   loaded but never used.
// - Appearance tokens are one multi-head attention of the visual tokens over
//   SALAD's backbone tokens, plus the visual tokens (a residual), not a sum of
//   separately embedded streams.
// - Geometry tokens come from a 16x16 stride-16 convolution of the point maps
//   (references: points in the primary reference's frame; new views: their
//   camera-frame points) through a residual adapter, and are added to both
//   decoder stacks' input at every block, not only at the first.
// - Each view carries 17 pose tokens (VGGT-Omega's camera and register tokens
//   through an adapter plus a learned embedding), which skip RoPE. In the
//   reference stack's cross-attention only the patch tokens query (the pose
//   tokens get a zero update); in the registering stack all tokens query.
// - Cross-attention runs against every view of the other stack separately and
//   the projected results are max-pooled over those views.
// - Both stacks read the other stack's input of the same block (not its
//   output), and share one final LayerNorm.
// - The pose head projects every view's pose tokens to 2048 and runs
//   VGGT-Omega's camera head (4 blocks over all views' tokens) on them.
#pragma once

#include <cstdint>
#include <vector>

#include <torch/torch.h>

#include "magist3r/nn/magma/magma_config.h"
#include "magist3r/nn/vggt/layers.h"
#include "magist3r/nn/vggt_omega/vggt_omega_model.h"

namespace magist3r::magma {

using vggt::Conv2d;
using vggt::LayerNorm;
using vggt::Linear;
using vggt::RopeTables;

// qkv, proj (layers.Attention).
class SelfAttentionImpl : public torch::nn::Module {
 public:
  SelfAttentionImpl(int64_t dim, int64_t num_heads, const torch::TensorOptions& opts);
  Linear qkv{nullptr}, proj{nullptr};
  int64_t num_heads;
};
TORCH_MODULE(SelfAttention);

// projq, projk, projv, proj (layers.CrossAttention).
class CrossAttentionImpl : public torch::nn::Module {
 public:
  CrossAttentionImpl(int64_t dim, int64_t num_heads, const torch::TensorOptions& opts);
  Linear projq{nullptr}, projk{nullptr}, projv{nullptr}, proj{nullptr};
  int64_t num_heads;
};
TORCH_MODULE(CrossAttention);

// One block of a decoder stack (layers.DecoderBlock, run by decoder.block_forward).
class DecoderBlockImpl : public torch::nn::Module {
 public:
  DecoderBlockImpl(int64_t dim, int64_t num_heads, const torch::TensorOptions& opts);
  // xs [Vx, Nx, C] (this stack's views), ys [Vy, Ny, C] (the other stack's);
  // the first n_pose tokens of each view are pose tokens, the rest the grid
  // tokens whose RoPE tables are `rope`. mask_pose: only grid tokens query in
  // the cross-attention.
  torch::Tensor forward(const torch::Tensor& xs, const torch::Tensor& ys, const RopeTables& rope, int64_t n_pose,
                        bool mask_pose, int64_t chunk_bytes);
  LayerNorm norm1{nullptr}, norm2{nullptr}, norm3{nullptr}, norm_y{nullptr};
  SelfAttention attn{nullptr};
  CrossAttention cross_attn{nullptr};
  vggt::Mlp mlp{nullptr};
};
TORCH_MODULE(DecoderBlock);

// nn.Sequential(LayerNorm, Linear, GELU, Linear) as "net.0", "net.1", "net.3"
// (fusion.TokenAdapter; with residual, fusion.ResidualAdapter).
class AdapterImpl : public torch::nn::Module {
 public:
  AdapterImpl(int64_t in, int64_t out, bool residual, const torch::TensorOptions& opts);
  torch::Tensor forward(const torch::Tensor& x);
  LayerNorm norm{nullptr};
  Linear fc1{nullptr}, fc2{nullptr};
  bool residual;
};
TORCH_MODULE(Adapter);

// nn.MultiheadAttention(dim, heads, batch_first=True) with its parameter names
// (in_proj_weight, in_proj_bias, out_proj.weight, out_proj.bias).
class MultiheadAttentionImpl : public torch::nn::Module {
 public:
  MultiheadAttentionImpl(int64_t dim, int64_t num_heads, const torch::TensorOptions& opts);
  torch::Tensor forward(const torch::Tensor& query, const torch::Tensor& key_value, int64_t chunk_bytes);
  torch::Tensor in_proj_weight, in_proj_bias;
  Linear out_proj{nullptr};
  int64_t num_heads;
};
TORCH_MODULE(MultiheadAttention);

// fusion.SpatialCrossAttention: attn(norm_q(visual), norm_kv(spatial)) + visual.
class SpatialCrossAttentionImpl : public torch::nn::Module {
 public:
  SpatialCrossAttentionImpl(int64_t dim, int64_t num_heads, const torch::TensorOptions& opts);
  torch::Tensor forward(const torch::Tensor& visual, const torch::Tensor& spatial, int64_t chunk_bytes);
  LayerNorm norm_q{nullptr}, norm_kv{nullptr};
  MultiheadAttention attn{nullptr};
};
TORCH_MODULE(SpatialCrossAttention);

struct FusedTokens {
  torch::Tensor visual;    // [V, N, D] appearance tokens
  torch::Tensor geometry;  // [V, N, D]
  torch::Tensor pose;      // [V, n, D]
};

// fusion.MagmaFusion.
class FusionImpl : public torch::nn::Module {
 public:
  FusionImpl(const MagmaConfig& c, const torch::TensorOptions& opts);
  FusedTokens forward(const torch::Tensor& visual, const torch::Tensor& geometry, const torch::Tensor& spatial,
                      const torch::Tensor& pose, int64_t chunk_bytes);
  Adapter visual_adapter{nullptr}, spatial_adapter{nullptr}, geometry_adapter{nullptr}, pose_adapter{nullptr};
  SpatialCrossAttention cross_attn{nullptr};
  torch::Tensor pose_pos_embed;
};
TORCH_MODULE(Fusion);

// layers.LinearPts3d: Linear to 4 * patch^2, pixel shuffle, then points
// xyz / |xyz| * expm1(|xyz|) and confidence 1 + exp(c).
class LinearPts3dImpl : public torch::nn::Module {
 public:
  LinearPts3dImpl(int64_t dim, int64_t patch, const torch::TensorOptions& opts);
  // tokens [V, grid^2, dim] -> (points [V, res, res, 3], confidence [V, res, res]).
  std::pair<torch::Tensor, torch::Tensor> forward(const torch::Tensor& tokens, int64_t res);
  Linear proj{nullptr};
  int64_t patch;
};
TORCH_MODULE(LinearPts3d);

// pose_head.MagmaPoseHead: in_proj to dim_in, then VGGT-Omega's camera head.
class PoseHeadImpl : public torch::nn::Module {
 public:
  PoseHeadImpl(const MagmaConfig& c, const torch::TensorOptions& opts);
  // pose tokens [V, n, dec_dim] (references first) -> pose encodings [V, 9].
  torch::Tensor forward(const torch::Tensor& pose_tokens, int64_t chunk_bytes);
  Linear in_proj{nullptr};
  vggt_omega::CameraHead camera_head{nullptr};
};
TORCH_MODULE(PoseHead);

struct MagmaInputs {
  torch::Tensor ref_pts;       // [R, res, res, 3] in the primary reference's frame, normalised
  torch::Tensor src_pts;       // [S, res, res, 3] camera frame, each view normalised
  torch::Tensor vggt_tokens;   // [R + S, grid^2, vggt_dim], references first
  torch::Tensor pose_tokens;   // [R + S, num_pose_tokens, vggt_dim]
  torch::Tensor salad_tokens;  // [R + S, grid^2, salad_dim]
};

struct MagmaOutput {
  torch::Tensor pts3d;     // [R + S, res, res, 3]: references' pts3d, then the new views' pts3d_in_other_view
  torch::Tensor conf;      // [R + S, res, res]
  torch::Tensor pose_enc;  // [R + S, 9]
};

class MagmaModelImpl : public torch::nn::Module {
 public:
  MagmaModelImpl(const MagmaConfig& config, const torch::TensorOptions& opts);
  // Throws magist3r::Error naming the tensor whose shape is wrong.
  MagmaOutput forward(const MagmaInputs& in, int64_t chunk_bytes = 256LL << 20);
  const MagmaConfig& config() const { return config_; }

  std::shared_ptr<torch::nn::Module> patch_embed;  // holds proj (unused at run time)
  Conv2d patch_embed_proj{nullptr};
  LayerNorm enc_norm{nullptr};
  Linear decoder_embed{nullptr};
  torch::nn::ModuleList mv_dec_blocks1{nullptr}, mv_dec_blocks2{nullptr};
  std::vector<DecoderBlock> blocks1, blocks2;
  LayerNorm dec_norm{nullptr};
  LinearPts3d downstream_head1{nullptr}, downstream_head2{nullptr};
  torch::Tensor void_pe_token;
  Conv2d ponit_embedder{nullptr};  // sic: the checkpoint's name
  Fusion fusion{nullptr};
  PoseHead pose_head{nullptr};

 private:
  MagmaConfig config_;
};
TORCH_MODULE(MagmaModel);

// "" when the file holds "fusion.pose_pos_embed"; "w." for a parity-vector
// file; throws naming the file and MagmaWeightsHelp() otherwise.
std::string DetectMagmaPrefix(const SafetensorsFile& file);

// Strict loading by the checkpoint's names; enc_blocks.* are ignored.
void LoadMagmaWeights(MagmaModelImpl& model, const SafetensorsFile& file, const std::string& prefix);

// Deterministic random weights (benchmarks, and the pipeline's tests at random weights).
void RandomizeMagmaWeights(MagmaModelImpl& model, uint64_t seed);

}  // namespace magist3r::magma
