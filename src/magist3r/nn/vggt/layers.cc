#include "magist3r/nn/vggt/layers.h"

#include <algorithm>
#include <cmath>

#include <torch/version.h>

namespace magist3r::vggt {

torch::Tensor EmptyParam(torch::IntArrayRef shape, const torch::TensorOptions& opts) {
  return torch::empty(shape, opts.requires_grad(false));
}

LinearImpl::LinearImpl(int64_t in, int64_t out, bool has_bias, const torch::TensorOptions& opts) {
  weight = register_parameter("weight", EmptyParam({out, in}, opts), false);
  if (has_bias) bias = register_parameter("bias", EmptyParam({out}, opts), false);
}

torch::Tensor LinearImpl::forward(const torch::Tensor& x) { return torch::linear(x, weight, bias); }

LayerNormImpl::LayerNormImpl(int64_t d, double e, bool affine, const torch::TensorOptions& opts)
    : dim(d), eps(e) {
  if (affine) {
    weight = register_parameter("weight", EmptyParam({d}, opts), false);
    bias = register_parameter("bias", EmptyParam({d}, opts), false);
  }
}

torch::Tensor LayerNormImpl::forward(const torch::Tensor& x) {
  // Under CPU autocast (LibTorch 1.13) a bf16 input meets float32 weights,
  // which the CPU kernel refuses: normalise in the weights' precision, as
  // CUDA autocast does for layer_norm. Same dtypes: unchanged.
  if (weight.defined() && x.scalar_type() != weight.scalar_type())
    return torch::layer_norm(x.to(weight.scalar_type()), {dim}, weight, bias, eps);
  return torch::layer_norm(x, {dim}, weight, bias, eps);
}

Conv2dImpl::Conv2dImpl(int64_t in, int64_t out, int64_t kernel, int64_t s, int64_t p, bool has_bias,
                       const torch::TensorOptions& opts)
    : stride(s), padding(p) {
  weight = register_parameter("weight", EmptyParam({out, in, kernel, kernel}, opts), false);
  if (has_bias) bias = register_parameter("bias", EmptyParam({out}, opts), false);
}

torch::Tensor Conv2dImpl::forward(const torch::Tensor& x) {
  return torch::conv2d(x, weight, bias, {stride, stride}, {padding, padding});
}

ConvTranspose2dImpl::ConvTranspose2dImpl(int64_t in, int64_t out, int64_t kernel, int64_t s,
                                         const torch::TensorOptions& opts)
    : stride(s) {
  weight = register_parameter("weight", EmptyParam({in, out, kernel, kernel}, opts), false);
  bias = register_parameter("bias", EmptyParam({out}, opts), false);
}

torch::Tensor ConvTranspose2dImpl::forward(const torch::Tensor& x) {
  return torch::conv_transpose2d(x, weight, bias, {stride, stride});
}

LayerScaleImpl::LayerScaleImpl(int64_t dim, const torch::TensorOptions& opts) {
  gamma = register_parameter("gamma", EmptyParam({dim}, opts), false);
}

torch::Tensor LayerScaleImpl::forward(const torch::Tensor& x) { return x * gamma; }

MlpImpl::MlpImpl(int64_t in, int64_t hidden, int64_t out, const torch::TensorOptions& opts) {
  fc1 = register_module("fc1", Linear(in, hidden, true, opts));
  fc2 = register_module("fc2", Linear(hidden, out, true, opts));
}

torch::Tensor MlpImpl::forward(const torch::Tensor& x) {
  return fc2(torch::gelu(fc1(x)));
}

RopeTables RopeTables::Reshaped(int64_t batch, int64_t tokens) const {
  auto r = [&](const torch::Tensor& t) { return t.reshape({batch, 1, tokens, t.size(-1)}); };
  return {r(cos_y), r(sin_y), r(cos_x), r(sin_x)};
}

RopeTables MakeRopeTables(const torch::Tensor& positions, int64_t head_dim, double frequency,
                          torch::ScalarType dtype, int64_t max_position) {
  // Reference: each spatial direction gets head_dim / 2 features; the
  // frequencies are base^(-2i / dim) for i < dim / 2, duplicated.
  const int64_t dim = head_dim / 2;
  const auto dev = positions.device();
  if (max_position < 0) max_position = positions.max().item<int64_t>() + 1;
  const auto f32 = torch::TensorOptions().dtype(torch::kFloat32).device(dev);
  torch::Tensor exponents = torch::arange(0, dim, 2, f32.dtype(torch::kInt64)).to(torch::kFloat32) / dim;
  torch::Tensor inv_freq = 1.0 / torch::pow(frequency, exponents);
  torch::Tensor pos = torch::arange(max_position, f32);
  torch::Tensor angles = torch::outer(pos, inv_freq).to(dtype);
  angles = torch::cat({angles, angles}, -1);
  torch::Tensor cos_table = angles.cos().to(dtype);
  torch::Tensor sin_table = angles.sin().to(dtype);
  auto lookup = [&](const torch::Tensor& table, int64_t axis) {
    torch::Tensor idx = positions.select(-1, axis);  // [B, N]
    return torch::embedding(table, idx).unsqueeze(1);  // [B, 1, N, dim]
  };
  return {lookup(cos_table, 0), lookup(sin_table, 0), lookup(cos_table, 1), lookup(sin_table, 1)};
}

namespace {
torch::Tensor RotateHalf(const torch::Tensor& x) {
  const int64_t d = x.size(-1);
  return torch::cat({-x.narrow(-1, d / 2, d - d / 2), x.narrow(-1, 0, d / 2)}, -1);
}
}  // namespace

torch::Tensor ApplyRope2D(const torch::Tensor& tokens, const RopeTables& t) {
  const int64_t half = tokens.size(-1) / 2;
  torch::Tensor vertical = tokens.narrow(-1, 0, half);
  torch::Tensor horizontal = tokens.narrow(-1, half, tokens.size(-1) - half);
  vertical = vertical * t.cos_y + RotateHalf(vertical) * t.sin_y;
  horizontal = horizontal * t.cos_x + RotateHalf(horizontal) * t.sin_x;
  return torch::cat({vertical, horizontal}, -1);
}

torch::Tensor Attend(const torch::Tensor& q, const torch::Tensor& k, const torch::Tensor& v,
                     int64_t chunk_bytes) {
#if TORCH_VERSION_MAJOR >= 2
  if (q.is_cuda()) return at::scaled_dot_product_attention(q, k, v);
#endif
  const int64_t batch = q.size(0), heads = q.size(1), n = q.size(2), d = q.size(3);
  const int64_t nk = k.size(2);
  const double scale = 1.0 / std::sqrt(static_cast<double>(d));
  const torch::Tensor kt = k.transpose(-2, -1);
  // Scores and their softmax exist at the same time: two buffers per query row.
  const int64_t per_query = 2 * batch * heads * nk * static_cast<int64_t>(q.element_size());
  const int64_t chunk = std::max<int64_t>(1, chunk_bytes / std::max<int64_t>(per_query, 1));
  if (chunk >= n) {
    return torch::matmul(torch::softmax(torch::matmul(q, kt) * scale, -1), v);
  }
  torch::Tensor out = torch::empty({batch, heads, n, v.size(3)}, q.options());
  for (int64_t start = 0; start < n; start += chunk) {
    const int64_t len = std::min(chunk, n - start);
    torch::Tensor scores = torch::matmul(q.narrow(2, start, len), kt);
    scores.mul_(scale);
    torch::Tensor probs = torch::softmax(scores, -1);
    scores = torch::Tensor();
    torch::Tensor dst = out.narrow(2, start, len);
    dst.copy_(torch::matmul(probs, v));
  }
  return out;
}

AttentionImpl::AttentionImpl(int64_t dim, int64_t heads, bool qk_norm, const torch::TensorOptions& opts)
    : num_heads(heads), head_dim(dim / heads) {
  qkv = register_module("qkv", Linear(dim, 3 * dim, true, opts));
  if (qk_norm) {
    q_norm = register_module("q_norm", LayerNorm(head_dim, 1e-5, true, opts));
    k_norm = register_module("k_norm", LayerNorm(head_dim, 1e-5, true, opts));
  }
  proj = register_module("proj", Linear(dim, dim, true, opts));
}

torch::Tensor AttentionImpl::forward(const torch::Tensor& x, const AttentionContext& ctx) {
  const int64_t b = x.size(0), n = x.size(1), c = x.size(2);
  torch::Tensor qkv_out = qkv(x).reshape({b, n, 3, num_heads, head_dim}).permute({2, 0, 3, 1, 4});
  torch::Tensor q = qkv_out[0], k = qkv_out[1], v = qkv_out[2];
  if (!q_norm.is_empty()) {
    q = q_norm(q);
    k = k_norm(k);
  }
  if (ctx.rope != nullptr) {
    q = ApplyRope2D(q, *ctx.rope);
    k = ApplyRope2D(k, *ctx.rope);
  }
  torch::Tensor out = Attend(q, k, v, ctx.chunk_bytes);
  out = out.transpose(1, 2).reshape({b, n, c});
  return proj(out);
}

BlockImpl::BlockImpl(int64_t dim, int64_t heads, double mlp_ratio, bool qk_norm, double norm_eps,
                     const torch::TensorOptions& opts) {
  norm1 = register_module("norm1", LayerNorm(dim, norm_eps, true, opts));
  attn = register_module("attn", Attention(dim, heads, qk_norm, opts));
  ls1 = register_module("ls1", LayerScale(dim, opts));
  norm2 = register_module("norm2", LayerNorm(dim, norm_eps, true, opts));
  const int64_t hidden = static_cast<int64_t>(dim * mlp_ratio);
  mlp = register_module("mlp", Mlp(dim, hidden, dim, opts));
  ls2 = register_module("ls2", LayerScale(dim, opts));
}

torch::Tensor BlockImpl::forward(const torch::Tensor& x, const AttentionContext& ctx) {
  torch::Tensor y = x + ls1(attn(norm1(x), ctx));
  return y + ls2(mlp(norm2(y)));
}

}  // namespace magist3r::vggt
