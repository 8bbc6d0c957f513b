#include "magist3r/nn/vggt_omega/vggt_omega_model.h"

#include <cmath>
#include <set>
#include <sstream>

#include "magist3r/nn/torch_runtime.h"
#include "magist3r/nn/vggt/dpt_head.h"
#include "magist3r/nn/vggt/vggt_model.h"
#include "magist3r/nn/vggt/weights.h"
#include "magist3r/util/check.h"

namespace magist3r::vggt_omega {
namespace {

namespace F = torch::nn::functional;
using vggt::EmptyParam;

torch::Tensor RotateHalf(const torch::Tensor& x) {
  const int64_t d = x.size(-1);
  return torch::cat({-x.narrow(-1, d / 2, d - d / 2), x.narrow(-1, 0, d / 2)}, -1);
}

// Rotates the tokens after the first N - HW (q or k [B, H, N, D]).
torch::Tensor ApplyRope(const torch::Tensor& x, const Rope& rope) {
  const int64_t n = x.size(2), hw = rope.sin.size(0);
  const int64_t prefix = n - hw;
  MAGIST3R_CHECK(prefix >= 0, "RoPE table for ", hw, " tokens, sequence of ", n);
  torch::Tensor tail = x.narrow(2, prefix, hw);
  tail = tail * rope.cos + RotateHalf(tail) * rope.sin;
  if (prefix == 0) return tail;
  return torch::cat({x.narrow(2, 0, prefix), tail}, 2);
}

bool EndsWith(const std::string& s, const std::string& suffix) {
  return s.size() >= suffix.size() && s.compare(s.size() - suffix.size(), suffix.size(), suffix) == 0;
}

torch::Tensor ResizeBilinear(const torch::Tensor& x, int64_t h, int64_t w) {
  if (x.size(2) == h && x.size(3) == w) return x;  // custom_interpolate returns x unchanged
  return F::interpolate(x, F::InterpolateFuncOptions()
                               .size(std::vector<int64_t>{h, w})
                               .mode(torch::kBilinear)
                               .align_corners(true));
}

}  // namespace

QkvLinearImpl::QkvLinearImpl(int64_t in, int64_t out, bool has_bias, bool masked, const torch::TensorOptions& opts) {
  weight = register_parameter("weight", EmptyParam({out, in}, opts), false);
  if (has_bias) {
    bias = register_parameter("bias", EmptyParam({out}, opts), false);
    if (masked) bias_mask = register_buffer("bias_mask", EmptyParam({out}, opts));
  }
}

torch::Tensor QkvLinearImpl::forward(const torch::Tensor& x) {
  if (bias_mask.defined()) return torch::linear(x, weight, bias * bias_mask.to(bias.scalar_type()));
  return torch::linear(x, weight, bias);
}

NormImpl::NormImpl(const std::string& kind, int64_t d, const torch::TensorOptions& opts) : dim(d) {
  MAGIST3R_CHECK(kind == "layernorm" || kind == "layernormbf16" || kind == "rmsnorm", "norm kind ", kind);
  rms = kind == "rmsnorm";
  eps = kind == "layernorm" ? 1e-6 : 1e-5;
  weight = register_parameter("weight", EmptyParam({d}, opts), false);
  if (!rms) bias = register_parameter("bias", EmptyParam({d}, opts), false);
}

torch::Tensor NormImpl::forward(const torch::Tensor& x) {
  if (!rms) return torch::layer_norm(x, {dim}, weight, bias, eps);
  torch::Tensor xf = x.to(torch::kFloat32);
  torch::Tensor normed = xf * torch::rsqrt(xf.pow(2).mean(-1, /*keepdim=*/true) + eps);
  return normed.to(x.scalar_type()) * weight;
}

MlpImpl::MlpImpl(int64_t dim, int64_t hidden, bool bias, const torch::TensorOptions& opts) {
  fc1 = register_module("fc1", Linear(dim, hidden, bias, opts));
  fc2 = register_module("fc2", Linear(hidden, dim, bias, opts));
}

torch::Tensor MlpImpl::forward(const torch::Tensor& x) { return fc2(torch::gelu(fc1(x))); }

AttentionImpl::AttentionImpl(const BlockOptions& o, const torch::TensorOptions& opts)
    : num_heads(o.num_heads), head_dim(o.dim / o.num_heads) {
  if (o.qk_norm) {
    q_norm = register_module("q_norm", LayerNorm(head_dim, 1e-5, true, opts));
    k_norm = register_module("k_norm", LayerNorm(head_dim, 1e-5, true, opts));
  }
  qkv = register_module("qkv", QkvLinear(o.dim, 3 * o.dim, o.qkv_bias, o.mask_k_bias, opts));
  proj = register_module("proj", Linear(o.dim, o.dim, o.proj_bias, opts));
}

torch::Tensor AttentionImpl::forward(const torch::Tensor& x, const Rope& rope, int64_t chunk_bytes) {
  const int64_t b = x.size(0), n = x.size(1), c = x.size(2);
  torch::Tensor qkv_out = qkv(x).reshape({b, n, 3, num_heads, head_dim}).permute({2, 0, 3, 1, 4});
  torch::Tensor q = qkv_out[0], k = qkv_out[1], v = qkv_out[2];
  if (!q_norm.is_empty()) {
    q = q_norm(q);
    k = k_norm(k);
  }
  if (rope.defined()) {
    q = ApplyRope(q, rope);
    k = ApplyRope(k, rope);
  }
  torch::Tensor out = vggt::Attend(q, k, v, chunk_bytes);
  return proj(out.transpose(1, 2).reshape({b, n, c}));
}

BlockImpl::BlockImpl(const BlockOptions& o, const torch::TensorOptions& opts) {
  norm1 = register_module("norm1", Norm(o.norm, o.dim, opts));
  attn = register_module("attn", Attention(o, opts));
  if (o.layer_scale) ls1 = register_module("ls1", LayerScale(o.dim, opts));
  norm2 = register_module("norm2", Norm(o.norm, o.dim, opts));
  mlp = register_module("mlp", Mlp(o.dim, static_cast<int64_t>(o.dim * o.ffn_ratio), o.ffn_bias, opts));
  if (o.layer_scale) ls2 = register_module("ls2", LayerScale(o.dim, opts));
}

torch::Tensor BlockImpl::forward(const torch::Tensor& x, const Rope& rope, int64_t chunk_bytes) {
  torch::Tensor a = attn(norm1(x), rope, chunk_bytes);
  torch::Tensor y = x + (ls1.is_empty() ? a : ls1(a));
  torch::Tensor m = mlp(norm2(y));
  return y + (ls2.is_empty() ? m : ls2(m));
}

RopeEmbedImpl::RopeEmbedImpl(int64_t embed_dim, int64_t num_heads, std::string coords,
                             const torch::TensorOptions& opts)
    : head_dim(embed_dim / num_heads), normalize_coords(std::move(coords)) {
  periods = register_buffer("periods", EmptyParam({head_dim / 4}, opts.dtype(torch::kFloat32)));
}

void RopeEmbedImpl::InitPeriods(std::optional<double> base, std::optional<double> min_period,
                                std::optional<double> max_period) {
  torch::NoGradGuard no_grad;
  const auto f32 = torch::TensorOptions().dtype(torch::kFloat32);
  const int64_t n = head_dim / 4;
  torch::Tensor p;
  if (base) {
    p = torch::pow(*base, 2 * torch::arange(n, f32) / (head_dim / 2));
  } else {
    const double b = *max_period / *min_period;
    p = torch::pow(b, torch::linspace(0, 1, n, f32)) / b * *max_period;
  }
  periods.copy_(p.to(periods.device()));
}

Rope RopeEmbedImpl::forward(int64_t h, int64_t w) {
  const auto dd = torch::TensorOptions().dtype(torch::kFloat32).device(periods.device());
  double dh = 0, dw = 0;
  if (normalize_coords == "max") {
    dh = dw = static_cast<double>(std::max(h, w));
  } else if (normalize_coords == "min") {
    dh = dw = static_cast<double>(std::min(h, w));
  } else {
    dh = static_cast<double>(h);
    dw = static_cast<double>(w);
  }
  torch::Tensor ch = torch::arange(0.5, static_cast<double>(h), dd) / dh;
  torch::Tensor cw = torch::arange(0.5, static_cast<double>(w), dd) / dw;
  auto grid = torch::meshgrid({ch, cw}, "ij");
  torch::Tensor coords = torch::stack({grid[0], grid[1]}, -1).flatten(0, 1);  // [HW, 2]
  coords = 2.0 * coords - 1.0;
  torch::Tensor angles = (coords.unsqueeze(-1) * (2 * M_PI)) / periods.view({1, 1, -1});  // [HW, 2, D/4]
  angles = angles.flatten(1, 2).tile({2});                                                 // [HW, D]
  return {torch::sin(angles), torch::cos(angles)};
}

PatchEmbedImpl::PatchEmbedImpl(const VggtOmegaConfig& c, const torch::TensorOptions& opts) {
  const auto& pe = c.patch_embed;
  const int64_t dim = c.embed_dim;
  patch_embed = register_module("patch_embed", std::make_shared<torch::nn::Module>("PatchEmbed"));
  proj = Conv2d(3, dim, c.patch_size, c.patch_size, 0, true, opts);
  patch_embed->register_module("proj", proj);
  cls_token = register_parameter("cls_token", EmptyParam({1, 1, dim}, opts), false);
  if (pe.n_storage_tokens > 0)
    storage_tokens = register_parameter("storage_tokens", EmptyParam({1, pe.n_storage_tokens, dim}, opts), false);
  mask_token = register_parameter("mask_token", EmptyParam({1, dim}, opts), false);
  rope_embed = register_module("rope_embed", RopeEmbed(dim, pe.num_heads, pe.pos_embed_rope_normalize_coords, opts));
  BlockOptions o;
  o.dim = dim;
  o.num_heads = pe.num_heads;
  o.ffn_ratio = pe.ffn_ratio;
  o.qkv_bias = pe.qkv_bias;
  o.proj_bias = pe.proj_bias;
  o.ffn_bias = pe.ffn_bias;
  o.layer_scale = pe.layerscale_init.has_value() && *pe.layerscale_init != 0.0;
  o.qk_norm = false;
  o.mask_k_bias = pe.mask_k_bias;
  o.norm = pe.norm_layer;
  blocks = register_module("blocks", torch::nn::ModuleList());
  for (int i = 0; i < pe.depth; ++i) {
    block_list.push_back(Block(o, opts));
    blocks->push_back(block_list.back());
  }
  norm = register_module("norm", Norm(pe.norm_layer, dim, opts));
  if (pe.untie_cls_and_patch_norms) cls_norm = register_module("cls_norm", Norm(pe.norm_layer, dim, opts));
  if (pe.untie_global_and_local_cls_norm)
    local_cls_norm = register_module("local_cls_norm", Norm(pe.norm_layer, dim, opts));
}

torch::Tensor PatchEmbedImpl::forward(const torch::Tensor& images, int64_t chunk_bytes) {
  torch::Tensor x = proj(images);  // [B, C, h, w]
  const int64_t b = x.size(0), h = x.size(2), w = x.size(3);
  x = x.flatten(2).transpose(1, 2);  // [B, hw, C]
  torch::Tensor cls = cls_token + 0 * mask_token;
  std::vector<torch::Tensor> parts = {cls.expand({b, -1, -1})};
  if (storage_tokens.defined()) parts.push_back(storage_tokens.expand({b, -1, -1}));
  parts.push_back(x);
  x = torch::cat(parts, 1);
  const int64_t prefix = x.size(1) - h * w;
  const Rope rope = rope_embed(h, w);
  for (auto& blk : block_list) x = blk(x, rope, chunk_bytes);
  // The final norm is per token: normalising the patch tokens alone is the same.
  return norm(x.narrow(1, prefix, h * w));
}

AggregatorImpl::AggregatorImpl(const VggtOmegaConfig& c, const torch::TensorOptions& opts) : config_(c) {
  const int64_t dim = c.embed_dim;
  patch_embed = register_module("patch_embed", PatchEmbed(c, opts));
  rope_embed = register_module("rope_embed", RopeEmbed(dim, c.num_heads, "max", opts));
  BlockOptions o;
  o.dim = dim;
  o.num_heads = c.num_heads;
  o.ffn_ratio = c.mlp_ratio;
  o.qk_norm = true;
  o.mask_k_bias = true;
  o.norm = "layernormbf16";  // nn.LayerNorm's default eps 1e-5
  frame_blocks = register_module("frame_blocks", torch::nn::ModuleList());
  inter_frame_blocks = register_module("inter_frame_blocks", torch::nn::ModuleList());
  for (int i = 0; i < c.depth; ++i) {
    frame_list.push_back(Block(o, opts));
    frame_blocks->push_back(frame_list.back());
  }
  for (int i = 0; i < c.depth; ++i) {
    inter_list.push_back(Block(o, opts));
    inter_frame_blocks->push_back(inter_list.back());
  }
  camera_token = register_parameter("camera_token", EmptyParam({1, 2, 1, dim}, opts), false);
  register_token =
      register_parameter("register_token", EmptyParam({1, 2, c.num_register_tokens, dim}, opts), false);
  register_only_.assign(c.depth, false);
  for (int i : c.register_attention_block_indices) register_only_[i] = true;
}

torch::Tensor AggregatorImpl::Embed(const torch::Tensor& images_in, int64_t chunk_bytes, int64_t windows) {
  const int64_t total = images_in.size(0);
  MAGIST3R_REQUIRE(windows >= 1 && total % windows == 0, "VGGT-Omega: ", total, " frames are not ", windows,
                   " windows of equal length");
  const int64_t s = total / windows;  // frames per window
  const auto fopts = images_in.options().dtype(torch::kFloat32);
  const torch::Tensor mean = torch::tensor({0.485f, 0.456f, 0.406f}, fopts).view({1, 3, 1, 1});
  const torch::Tensor stdev = torch::tensor({0.229f, 0.224f, 0.225f}, fopts).view({1, 3, 1, 1});
  const torch::Tensor images = (images_in - mean) / stdev;

  auto per_frame = [&](const torch::Tensor& t) {  // [1, 2, n, C] -> [windows * S, n, C]
    torch::Tensor first = t.select(1, 0);
    torch::Tensor one = s == 1 ? first : torch::cat({first, t.select(1, 1).expand({s - 1, t.size(2), t.size(3)})}, 0);
    return windows == 1 ? one : one.repeat({windows, 1, 1});
  };
  torch::Tensor patches = patch_embed(images, chunk_bytes);
  return torch::cat({per_frame(camera_token), per_frame(register_token), patches}, 1);
}

torch::Tensor AggregatorImpl::RunBlocks(torch::Tensor tokens, int64_t grid_h, int64_t grid_w, int first, int last,
                                        int64_t chunk_bytes, int64_t windows, std::map<int, torch::Tensor>* cached,
                                        int capture_before, torch::Tensor* captured) {
  const int64_t total = tokens.size(0), p = tokens.size(1), c = tokens.size(2);
  MAGIST3R_REQUIRE(windows >= 1 && total % windows == 0, "VGGT-Omega: ", total, " frames are not ", windows,
                   " windows of equal length");
  MAGIST3R_REQUIRE(0 <= first && first <= last && last <= config_.depth, "VGGT-Omega: blocks [", first, ", ", last,
                   ") of ", config_.depth);
  const int64_t s = total / windows;
  const int64_t start = config_.patch_token_start();
  MAGIST3R_REQUIRE(p == start + grid_h * grid_w, "VGGT-Omega: ", p, " tokens per frame for a ", grid_h, "x", grid_w,
                   " patch grid and ", start, " camera and register tokens");
  const Rope rope = rope_embed(grid_h, grid_w);
  const std::set<int> keep(config_.cached_layer_indices.begin(), config_.cached_layer_indices.end());
  for (int i = first; i < last; ++i) {
    if (i == capture_before && captured) *captured = tokens;
    tokens = frame_list[i](tokens, rope, chunk_bytes);
    const torch::Tensor frame_tokens = tokens;
    if (!register_only_[i]) {
      tokens = inter_list[i](tokens.reshape({windows, s * p, c}), Rope{}, chunk_bytes).reshape({total, p, c});
    } else {
      torch::Tensor cr = tokens.narrow(1, 0, start).reshape({windows, s * start, c});
      cr = inter_list[i](cr, Rope{}, chunk_bytes).reshape({total, start, c});
      tokens = torch::cat({cr, tokens.narrow(1, start, p - start)}, 1);
    }
    if (cached && (keep.count(i) || i == last - 1)) (*cached)[i] = torch::cat({frame_tokens, tokens}, -1);
  }
  return tokens;
}

std::map<int, torch::Tensor> AggregatorImpl::forward(const torch::Tensor& images, int64_t chunk_bytes,
                                                     int64_t windows, int capture_before, torch::Tensor* captured) {
  std::map<int, torch::Tensor> out;
  RunBlocks(Embed(images, chunk_bytes, windows), images.size(2) / config_.patch_size,
            images.size(3) / config_.patch_size, 0, config_.depth, chunk_bytes, windows, &out, capture_before,
            captured);
  // Only the cached layers (the last one is cached in every released configuration).
  const std::set<int> keep(config_.cached_layer_indices.begin(), config_.cached_layer_indices.end());
  for (auto it = out.begin(); it != out.end();) it = keep.count(it->first) ? std::next(it) : out.erase(it);
  return out;
}

torch::Tensor AggregatorImpl::ForwardTail(const torch::Tensor& tokens, int64_t grid_h, int64_t grid_w, int first,
                                          int64_t chunk_bytes) {
  std::map<int, torch::Tensor> last;
  RunBlocks(tokens, grid_h, grid_w, first, config_.depth, chunk_bytes, 1, &last);
  return last.at(config_.depth - 1);
}

CameraHeadImpl::CameraHeadImpl(int64_t dim_in, const torch::TensorOptions& opts) {
  token_norm = register_module("token_norm", LayerNorm(dim_in, 1e-5, true, opts));
  BlockOptions o;
  o.dim = dim_in;
  o.num_heads = 16;
  o.ffn_ratio = 4.0;
  o.qk_norm = false;
  o.mask_k_bias = true;
  o.norm = "layernormbf16";
  trunk = register_module("trunk", torch::nn::ModuleList());
  for (int i = 0; i < 4; ++i) {
    trunk_list.push_back(Block(o, opts));
    trunk->push_back(trunk_list.back());
  }
  trunk_norm = register_module("trunk_norm", LayerNorm(dim_in, 1e-5, true, opts));
  camera_branch = register_module("camera_branch", torch::nn::ModuleList());
  branch0 = Linear(dim_in, dim_in / 2, true, opts);
  branch2 = Linear(dim_in / 2, 9, true, opts);
  camera_branch->push_back(branch0);
  camera_branch->push_back(torch::nn::GELU());
  camera_branch->push_back(branch2);
}

torch::Tensor CameraHeadImpl::forward(const torch::Tensor& final_tokens, int64_t start, int64_t chunk_bytes,
                                      int64_t windows) {
  const int64_t total = final_tokens.size(0), c = final_tokens.size(2);
  MAGIST3R_REQUIRE(windows >= 1 && total % windows == 0, "camera head: ", total, " frames are not ", windows,
                   " windows of equal length");
  torch::Tensor t = token_norm(final_tokens.narrow(1, 0, start).to(torch::kFloat32));
  t = t.reshape({windows, total / windows * start, c});
  for (auto& blk : trunk_list) t = blk(t, Rope{}, chunk_bytes);
  t = t.reshape({total, start, c}).select(1, 0);
  torch::Tensor raw = branch2(torch::gelu(branch0(trunk_norm(t))));
  return torch::cat({raw.narrow(-1, 0, 7), torch::relu(raw.narrow(-1, 7, 2)) + 0.01}, -1);
}

ResidualConvUnitImpl::ResidualConvUnitImpl(int64_t f, const torch::TensorOptions& opts) {
  conv1 = register_module("conv1", Conv2d(f, f, 3, 1, 1, true, opts));
  conv2 = register_module("conv2", Conv2d(f, f, 3, 1, 1, true, opts));
}

torch::Tensor ResidualConvUnitImpl::forward(const torch::Tensor& x) {
  // nn.ReLU(inplace=False) in VGGT-Omega: the skip adds x itself.
  return conv2(torch::relu(conv1(torch::relu(x)))) + x;
}

FeatureFusionBlockImpl::FeatureFusionBlockImpl(int64_t f, bool has_residual, const torch::TensorOptions& opts) {
  out_conv = register_module("out_conv", Conv2d(f, f, 1, 1, 0, true, opts));
  if (has_residual) resConfUnit1 = register_module("resConfUnit1", ResidualConvUnit(f, opts));
  resConfUnit2 = register_module("resConfUnit2", ResidualConvUnit(f, opts));
}

torch::Tensor FeatureFusionBlockImpl::forward(const torch::Tensor& x, const torch::Tensor& residual, int64_t h,
                                              int64_t w) {
  torch::Tensor out = x;
  if (!resConfUnit1.is_empty()) out = out + resConfUnit1(residual);
  out = resConfUnit2(out);
  return out_conv(ResizeBilinear(out, h, w));
}

DenseHeadImpl::DenseHeadImpl(const VggtOmegaConfig& c, const torch::TensorOptions& opts)
    : layer_idx_(c.dense_head.intermediate_layer_idx), patch_size_(c.patch_size) {
  const int64_t dim = 2 * c.embed_dim;
  const auto& oc = c.dense_head.out_channels;
  const int64_t features = c.dense_head.features;
  norm = register_module("norm", LayerNorm(dim, 1e-5, true, opts));
  projects = register_module("projects", torch::nn::ModuleList());
  for (int i = 0; i < 4; ++i) {
    project_list.push_back(Conv2d(dim, oc[i], 1, 1, 0, true, opts));
    projects->push_back(project_list.back());
  }
  resize_layers = register_module("resize_layers", torch::nn::ModuleList());
  resize0 = ConvTranspose2d(oc[0], oc[0], 4, 4, opts);
  resize1 = ConvTranspose2d(oc[1], oc[1], 2, 2, opts);
  resize3 = Conv2d(oc[3], oc[3], 3, 2, 1, true, opts);
  resize_layers->push_back(resize0);
  resize_layers->push_back(resize1);
  resize_layers->push_back(torch::nn::Identity());
  resize_layers->push_back(resize3);
  scratch = register_module("scratch", std::make_shared<torch::nn::Module>("scratch"));
  for (int i = 0; i < 4; ++i) {
    layer_rn.push_back(Conv2d(oc[i], features, 3, 1, 1, /*bias=*/false, opts));
    scratch->register_module("layer" + std::to_string(i + 1) + "_rn", layer_rn.back());
  }
  for (int i = 0; i < 4; ++i) {
    refinenet.push_back(FeatureFusionBlock(features, /*has_residual=*/i != 3, opts));
    scratch->register_module("refinenet" + std::to_string(i + 1), refinenet.back());
  }
  const int64_t shuffle = c.patch_size / 4;
  proj = register_module("proj", Conv2d(features, shuffle * shuffle, 1, 1, 0, true, opts));
  proj_conf = register_module("proj_conf", Conv2d(features, shuffle * shuffle, 1, 1, 0, true, opts));
}

std::pair<torch::Tensor, torch::Tensor> DenseHeadImpl::ForwardChunk(const std::map<int, torch::Tensor>& layers,
                                                                    int64_t start, int64_t s0, int64_t s1,
                                                                    int64_t h, int64_t w) {
  const int64_t n = s1 - s0;
  const int64_t ph = h / patch_size_, pw = w / patch_size_;
  const double aspect = static_cast<double>(w) / static_cast<double>(h);
  torch::Tensor feats[4];
  for (int i = 0; i < 4; ++i) {
    auto it = layers.find(layer_idx_[i]);
    MAGIST3R_CHECK(it != layers.end(), "aggregator layer ", layer_idx_[i], " was not cached");
    const torch::Tensor& tokens = it->second;
    torch::Tensor x = tokens.narrow(0, s0, n).narrow(1, start, tokens.size(1) - start).to(torch::kFloat32);
    x = norm(x);
    x = x.permute({0, 2, 1}).reshape({n, x.size(-1), ph, pw});
    x = project_list[i](x);
    x = x + vggt::DptPositionEmbedding(x.size(1), ph, pw, aspect, x.options());
    if (i == 0) x = resize0(x);
    if (i == 1) x = resize1(x);
    if (i == 3) x = resize3(x);
    feats[i] = x;
  }
  torch::Tensor l1 = layer_rn[0](feats[0]);
  torch::Tensor l2 = layer_rn[1](feats[1]);
  torch::Tensor l3 = layer_rn[2](feats[2]);
  torch::Tensor l4 = layer_rn[3](feats[3]);
  for (auto& f : feats) f = torch::Tensor();
  torch::Tensor out = refinenet[3]->forward(l4, torch::Tensor(), l3.size(2), l3.size(3));
  out = refinenet[2]->forward(out, l3, l2.size(2), l2.size(3));
  out = refinenet[1]->forward(out, l2, l1.size(2), l1.size(3));
  out = refinenet[0]->forward(out, l1, l1.size(2), l1.size(3));
  out = out + vggt::DptPositionEmbedding(out.size(1), out.size(2), out.size(3), aspect, out.options());
  const int64_t shuffle = patch_size_ / 4;
  torch::Tensor depth_logits = torch::pixel_shuffle(proj(out), shuffle).permute({0, 2, 3, 1});
  torch::Tensor conf_logits = torch::pixel_shuffle(proj_conf(out), shuffle).permute({0, 2, 3, 1}).squeeze(-1);
  return {torch::exp(depth_logits).contiguous(), (1.0 + torch::exp(conf_logits)).contiguous()};
}

std::pair<torch::Tensor, torch::Tensor> DenseHeadImpl::forward(const std::map<int, torch::Tensor>& layers,
                                                               int64_t start, int64_t h, int64_t w,
                                                               int64_t frames_chunk_size) {
  const int64_t s = layers.begin()->second.size(0);
  const int64_t chunk = frames_chunk_size > 0 ? frames_chunk_size : s;
  std::vector<torch::Tensor> depths, confs;
  for (int64_t s0 = 0; s0 < s; s0 += chunk) {
    auto [d, c] = ForwardChunk(layers, start, s0, std::min(s, s0 + chunk), h, w);
    depths.push_back(d);
    confs.push_back(c);
  }
  if (depths.size() == 1) return {depths[0], confs[0]};
  return {torch::cat(depths, 0), torch::cat(confs, 0)};
}

VggtOmegaModelImpl::VggtOmegaModelImpl(const VggtOmegaConfig& config, const torch::TensorOptions& opts)
    : config_(config) {
  config_.Check();
  aggregator = register_module("aggregator", Aggregator(config_, opts));
  if (config_.enable_camera) camera_head = register_module("camera_head", CameraHead(2 * config_.embed_dim, opts));
  if (config_.enable_depth) dense_head = register_module("dense_head", DenseHead(config_, opts));
}

Output VggtOmegaModelImpl::forward(const torch::Tensor& images, const ForwardOptions& options) {
  torch::NoGradGuard no_grad;
  MAGIST3R_REQUIRE(images.dim() == 4 && images.size(1) == 3, "VGGT-Omega input must be [S, 3, H, W], got ",
                   images.sizes());
  const int64_t h = images.size(2), w = images.size(3);
  MAGIST3R_REQUIRE(h > 0 && w > 0 && h % config_.patch_size == 0 && w % config_.patch_size == 0,
                   "VGGT-Omega input height and width must be positive multiples of ", config_.patch_size, ", got ",
                   h, "x", w);
  Output out;
  std::map<int, torch::Tensor> layers;
  {
    nn::Bf16Autocast autocast(images.is_cuda() ? options.cuda_bf16_autocast : options.cpu_bf16_autocast,
                              images.is_cuda());
    layers = aggregator(images.to(torch::kFloat32), options.attention_chunk_bytes, options.windows,
                        options.capture_before_block, &out.pre_tail);
  }
  if (out.pre_tail.defined()) out.pre_tail = out.pre_tail.to(torch::kFloat32).contiguous();
  // The heads in float32 (the reference: autocast off, tokens .float()).
  for (auto& [i, t] : layers) t = t.to(torch::kFloat32);
  const torch::Tensor& final_tokens = layers.at(config_.depth - 1);
  const int64_t start = config_.patch_token_start();
  out.camera_and_register_tokens = final_tokens.narrow(1, 0, start).contiguous();
  out.patch_tokens = final_tokens.narrow(1, start, final_tokens.size(1) - start).contiguous();
  if (!camera_head.is_empty()) {
    out.pose_enc = camera_head(final_tokens, start, options.attention_chunk_bytes, options.windows);
    std::tie(out.extrinsic, out.intrinsic) = vggt::PoseEncodingToExtrinsicIntrinsic(out.pose_enc, h, w);
  }
  if (!dense_head.is_empty()) {
    std::tie(out.depth, out.depth_conf) = dense_head(layers, start, h, w, options.frames_chunk_size);
  }
  if (options.keep_layers) out.layers = std::move(layers);
  return out;
}

std::vector<std::pair<std::string, std::vector<int64_t>>> StateDictShapes(const torch::nn::Module& module) {
  std::vector<std::pair<std::string, std::vector<int64_t>>> out;
  for (const auto& item : module.named_parameters(true)) out.emplace_back(item.key(), item.value().sizes().vec());
  for (const auto& item : module.named_buffers(true)) out.emplace_back(item.key(), item.value().sizes().vec());
  return out;
}

std::string WeightsHelp() {
  return "VGGT-Omega needs the released weights as safetensors: download vggt_omega_1b_416_reproduce.pt of the "
         "MAGiSt3R release (github.com/ZoranGong/magist3r, README: checkpoints) and convert it with "
         "`python3 scripts/convert_vggt_omega_checkpoint.py vggt_omega_1b_416_reproduce.pt "
         "vggt_omega_1b.safetensors` (needs Python with torch; a {'model': state_dict} file is unwrapped), "
         "then pass --weights vggt_omega_1b.safetensors";
}

std::string DetectWeightPrefix(const SafetensorsFile& file) {
  if (file.Contains("aggregator.camera_token")) return "";
  if (file.Contains("w.aggregator.camera_token")) return "w.";
  ThrowError(file.path(),
             " does not look like VGGT-Omega weights: no tensor 'aggregator.camera_token' (nor "
             "'w.aggregator.camera_token'). ",
             WeightsHelp());
}

void LoadWeights(torch::nn::Module& module, const SafetensorsFile& file, const std::string& prefix) {
  vggt::LoadWeights(module, file, prefix, "VGGT-Omega", WeightsHelp(), {"text_alignment_head."});
}

void InitBiasMasks(torch::nn::Module& module) {
  torch::NoGradGuard no_grad;
  for (auto& item : module.named_buffers(true)) {
    if (!EndsWith(item.key(), "bias_mask")) continue;
    torch::Tensor& b = item.value();
    const int64_t o = b.numel();
    b.fill_(1.0);
    b.narrow(0, o / 3, 2 * o / 3 - o / 3).zero_();
  }
}

void RandomizeWeights(VggtOmegaModelImpl& model, uint64_t seed) {
  torch::NoGradGuard no_grad;
  torch::manual_seed(seed);
  for (auto& item : model.named_parameters(true)) {
    const std::string& name = item.key();
    torch::Tensor& p = item.value();
    if (EndsWith(name, ".bias")) {
      p.zero_();
    } else if (EndsWith(name, ".gamma")) {
      p.fill_(0.01);
    } else if (p.dim() == 1 && EndsWith(name, ".weight")) {
      p.fill_(1.0);
    } else {
      p.normal_(0.0, 0.02);
    }
  }
  InitBiasMasks(model);
  const auto& pe = model.config().patch_embed;
  model.aggregator->patch_embed->rope_embed->InitPeriods(pe.pos_embed_rope_base, pe.pos_embed_rope_min_period,
                                                         pe.pos_embed_rope_max_period);
  model.aggregator->rope_embed->InitPeriods(100.0, std::nullopt, std::nullopt);
}

}  // namespace magist3r::vggt_omega
