// Building blocks of the VGGT port (torch). Internal to src/magist3r/nn.
//
// Every module registers its parameters under the exact names of the
// reference PyTorch modules (weight, bias, gamma, ...), so that the parameter
// names of the whole model are the released state_dict names. Parameters are
// created uninitialised with at::empty on the device/dtype of `opts` (the meta
// device works for shape-only models); the values come from the checkpoint.
#pragma once

#include <cstdint>
#include <vector>

#include <torch/torch.h>

namespace magist3r::vggt {

// Uninitialised parameter tensor (no gradient).
torch::Tensor EmptyParam(torch::IntArrayRef shape, const torch::TensorOptions& opts);

class LinearImpl : public torch::nn::Module {
 public:
  LinearImpl(int64_t in, int64_t out, bool bias, const torch::TensorOptions& opts);
  torch::Tensor forward(const torch::Tensor& x);
  torch::Tensor weight, bias;
};
TORCH_MODULE(Linear);

class LayerNormImpl : public torch::nn::Module {
 public:
  LayerNormImpl(int64_t dim, double eps, bool affine, const torch::TensorOptions& opts);
  torch::Tensor forward(const torch::Tensor& x);
  torch::Tensor weight, bias;
  int64_t dim;
  double eps;
};
TORCH_MODULE(LayerNorm);

class Conv2dImpl : public torch::nn::Module {
 public:
  Conv2dImpl(int64_t in, int64_t out, int64_t kernel, int64_t stride, int64_t padding, bool bias,
             const torch::TensorOptions& opts);
  torch::Tensor forward(const torch::Tensor& x);
  torch::Tensor weight, bias;
  int64_t stride, padding;
};
TORCH_MODULE(Conv2d);

class ConvTranspose2dImpl : public torch::nn::Module {
 public:
  ConvTranspose2dImpl(int64_t in, int64_t out, int64_t kernel, int64_t stride,
                      const torch::TensorOptions& opts);
  torch::Tensor forward(const torch::Tensor& x);
  torch::Tensor weight, bias;
  int64_t stride;
};
TORCH_MODULE(ConvTranspose2d);

// x * gamma
class LayerScaleImpl : public torch::nn::Module {
 public:
  LayerScaleImpl(int64_t dim, const torch::TensorOptions& opts);
  torch::Tensor forward(const torch::Tensor& x);
  torch::Tensor gamma;
};
TORCH_MODULE(LayerScale);

// fc1 -> GELU (exact) -> fc2
class MlpImpl : public torch::nn::Module {
 public:
  MlpImpl(int64_t in, int64_t hidden, int64_t out, const torch::TensorOptions& opts);
  torch::Tensor forward(const torch::Tensor& x);
  Linear fc1{nullptr}, fc2{nullptr};
};
TORCH_MODULE(Mlp);

// cos/sin tables of 2D RoPE for given token positions, shaped to broadcast
// over heads: [B, 1, N, head_dim / 2] each.
struct RopeTables {
  torch::Tensor cos_y, sin_y, cos_x, sin_x;
  bool defined() const { return cos_y.defined(); }
  // The same tables viewed for another batching of the same tokens
  // ([B*S, P] <-> [B, S*P]).
  RopeTables Reshaped(int64_t batch, int64_t tokens) const;
};

// 2D rotary position embedding (reference: RotaryPositionEmbedding2D): the
// first half of each head is rotated by the y position, the second by x.
// positions: [B, N, 2] int64 (y, x). max_position: one more than the largest
// position, when the caller knows it (-1: read from `positions`, which waits
// for the device: a host sync inside the window on a GPU).
RopeTables MakeRopeTables(const torch::Tensor& positions, int64_t head_dim, double frequency,
                          torch::ScalarType dtype, int64_t max_position = -1);
torch::Tensor ApplyRope2D(const torch::Tensor& tokens, const RopeTables& tables);

// softmax(q k^T * scale) v for q, k, v [B, H, N, D] without building more than
// about `chunk_bytes` of attention scores at once (chunked over queries). On
// CUDA with LibTorch >= 2.0 the fused kernel is used instead.
torch::Tensor Attend(const torch::Tensor& q, const torch::Tensor& k, const torch::Tensor& v,
                     int64_t chunk_bytes);

struct AttentionContext {
  const RopeTables* rope = nullptr;    // null: no RoPE
  int64_t chunk_bytes = 256LL << 20;   // attention score budget
};

class AttentionImpl : public torch::nn::Module {
 public:
  AttentionImpl(int64_t dim, int64_t num_heads, bool qk_norm, const torch::TensorOptions& opts);
  torch::Tensor forward(const torch::Tensor& x, const AttentionContext& ctx);
  Linear qkv{nullptr}, proj{nullptr};
  LayerNorm q_norm{nullptr}, k_norm{nullptr};
  int64_t num_heads, head_dim;
};
TORCH_MODULE(Attention);

// Pre-norm transformer block with layer scale:
//   x += ls1(attn(norm1(x))); x += ls2(mlp(norm2(x)))
class BlockImpl : public torch::nn::Module {
 public:
  BlockImpl(int64_t dim, int64_t num_heads, double mlp_ratio, bool qk_norm, double norm_eps,
            const torch::TensorOptions& opts);
  torch::Tensor forward(const torch::Tensor& x, const AttentionContext& ctx);
  LayerNorm norm1{nullptr}, norm2{nullptr};
  Attention attn{nullptr};
  LayerScale ls1{nullptr}, ls2{nullptr};
  Mlp mlp{nullptr};
};
TORCH_MODULE(Block);

}  // namespace magist3r::vggt
