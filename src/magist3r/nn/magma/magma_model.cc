#include "magist3r/nn/magma/magma_model.h"

#include <cmath>
#include <string>

#include "magist3r/nn/vggt/weights.h"
#include "magist3r/nn/magma/magma_runner.h"
#include "magist3r/util/check.h"

namespace magist3r::magma {
namespace {

constexpr double kDecoderEps = 1e-6;  // the decoder's LayerNorms
constexpr double kFusionEps = 1e-5;   // nn.LayerNorm's default, in fusion.py
constexpr double kRopeBase = 100.0;   // pos_embed/rope.py

// RoPE on the tokens after the first `skip` of x [B, H, N, K].
torch::Tensor RopeAfter(const torch::Tensor& x, const RopeTables& rope, int64_t skip) {
  if (skip == 0) return vggt::ApplyRope2D(x, rope);
  return torch::cat({x.narrow(2, 0, skip), vggt::ApplyRope2D(x.narrow(2, skip, x.size(2) - skip), rope)}, 2);
}

void RequireShape(const torch::Tensor& t, const char* name, const std::vector<int64_t>& want) {
  MAGIST3R_REQUIRE(t.defined(), "MAGMA input ", name, " is missing");
  bool ok = t.dim() == static_cast<int64_t>(want.size());
  for (std::size_t i = 0; ok && i < want.size(); ++i) ok = want[i] < 0 || t.size(i) == want[i];
  if (ok) return;
  std::string w = "[", g = "[";
  for (std::size_t i = 0; i < want.size(); ++i) w += (i ? ", " : "") + (want[i] < 0 ? std::string("?") : std::to_string(want[i]));
  for (int64_t i = 0; i < t.dim(); ++i) g += (i ? ", " : "") + std::to_string(t.size(i));
  ThrowError("MAGMA input ", name, " must be ", w, "], got ", g, "]");
}

}  // namespace

SelfAttentionImpl::SelfAttentionImpl(int64_t dim, int64_t heads, const torch::TensorOptions& opts)
    : num_heads(heads) {
  qkv = register_module("qkv", Linear(dim, 3 * dim, true, opts));
  proj = register_module("proj", Linear(dim, dim, true, opts));
}

CrossAttentionImpl::CrossAttentionImpl(int64_t dim, int64_t heads, const torch::TensorOptions& opts)
    : num_heads(heads) {
  projq = register_module("projq", Linear(dim, dim, true, opts));
  projk = register_module("projk", Linear(dim, dim, true, opts));
  projv = register_module("projv", Linear(dim, dim, true, opts));
  proj = register_module("proj", Linear(dim, dim, true, opts));
}

DecoderBlockImpl::DecoderBlockImpl(int64_t dim, int64_t heads, const torch::TensorOptions& opts) {
  norm1 = register_module("norm1", LayerNorm(dim, kDecoderEps, true, opts));
  norm2 = register_module("norm2", LayerNorm(dim, kDecoderEps, true, opts));
  norm3 = register_module("norm3", LayerNorm(dim, kDecoderEps, true, opts));
  norm_y = register_module("norm_y", LayerNorm(dim, kDecoderEps, true, opts));
  attn = register_module("attn", SelfAttention(dim, heads, opts));
  cross_attn = register_module("cross_attn", CrossAttention(dim, heads, opts));
  mlp = register_module("mlp", vggt::Mlp(dim, 4 * dim, dim, opts));
}

torch::Tensor DecoderBlockImpl::forward(const torch::Tensor& xs, const torch::Tensor& ys, const RopeTables& rope,
                                        int64_t n_pose, bool mask_pose, int64_t chunk_bytes) {
  const int64_t vx = xs.size(0), nx = xs.size(1), c = xs.size(2);
  const int64_t vy = ys.size(0), ny = ys.size(1);
  const int64_t h = attn->num_heads, k = c / h;
  // Self-attention over each view's tokens; the pose tokens skip RoPE.
  torch::Tensor x = xs;
  {
    torch::Tensor qkv = attn->qkv(norm1(x)).reshape({vx, nx, 3, h, k}).permute({2, 0, 3, 1, 4});  // [3, V, H, N, K]
    const torch::Tensor q = RopeAfter(qkv[0], rope, n_pose), kk = RopeAfter(qkv[1], rope, n_pose);
    torch::Tensor out = vggt::Attend(q, kk, qkv[2], chunk_bytes);  // [V, H, N, K]
    x = x + attn->proj(out.transpose(1, 2).reshape({vx, nx, c}));
  }
  // Cross-attention of every view to every view of the other stack, each pair
  // on its own, projected, then max-pooled over the other stack's views.
  torch::Tensor xn = norm2(x);
  const torch::Tensor yn = norm_y(ys);
  int64_t q_skip = n_pose;
  if (mask_pose) {
    xn = xn.narrow(1, n_pose, nx - n_pose);
    q_skip = 0;
  }
  const int64_t nq = xn.size(1);
  const torch::Tensor q = RopeAfter(cross_attn->projq(xn).reshape({vx, nq, h, k}).transpose(1, 2), rope, q_skip);
  const torch::Tensor kk = RopeAfter(cross_attn->projk(yn).reshape({vy, ny, h, k}).transpose(1, 2), rope, n_pose);
  const torch::Tensor v = cross_attn->projv(yn).reshape({vy, ny, h, k}).transpose(1, 2);
  // Pairs (x view i, y view j) as one batch of vx * vy, i major.
  const torch::Tensor q_pairs = q.unsqueeze(1).expand({vx, vy, h, nq, k}).reshape({vx * vy, h, nq, k});
  const torch::Tensor k_pairs = kk.unsqueeze(0).expand({vx, vy, h, ny, k}).reshape({vx * vy, h, ny, k});
  const torch::Tensor v_pairs = v.unsqueeze(0).expand({vx, vy, h, ny, k}).reshape({vx * vy, h, ny, k});
  torch::Tensor out = vggt::Attend(q_pairs, k_pairs, v_pairs, chunk_bytes);  // [vx * vy, H, nq, K]
  out = cross_attn->proj(out.transpose(1, 2).reshape({vx, vy, nq, c}));
  torch::Tensor merged = std::get<0>(out.max(1));  // [vx, nq, c]
  if (nq != nx) merged = torch::cat({merged.new_zeros({vx, nx - nq, c}), merged}, 1);
  x = x + merged;
  return x + mlp(norm3(x));
}

AdapterImpl::AdapterImpl(int64_t in, int64_t out, bool res, const torch::TensorOptions& opts) : residual(res) {
  auto net = register_module("net", torch::nn::ModuleList());
  norm = LayerNorm(in, kFusionEps, true, opts);
  fc1 = Linear(in, out, true, opts);
  fc2 = Linear(out, out, true, opts);
  net->push_back(norm);
  net->push_back(fc1);
  net->push_back(torch::nn::GELU());
  net->push_back(fc2);
}

torch::Tensor AdapterImpl::forward(const torch::Tensor& x) {
  torch::Tensor y = fc2(torch::gelu(fc1(norm(x))));
  return residual ? x + y : y;
}

MultiheadAttentionImpl::MultiheadAttentionImpl(int64_t dim, int64_t heads, const torch::TensorOptions& opts)
    : num_heads(heads) {
  in_proj_weight = register_parameter("in_proj_weight", vggt::EmptyParam({3 * dim, dim}, opts), false);
  in_proj_bias = register_parameter("in_proj_bias", vggt::EmptyParam({3 * dim}, opts), false);
  out_proj = register_module("out_proj", Linear(dim, dim, true, opts));
}

torch::Tensor MultiheadAttentionImpl::forward(const torch::Tensor& query, const torch::Tensor& key_value,
                                              int64_t chunk_bytes) {
  const int64_t b = query.size(0), nq = query.size(1), nk = key_value.size(1), d = query.size(2);
  const int64_t h = num_heads, k = d / h;
  const std::vector<torch::Tensor> w = in_proj_weight.chunk(3, 0), bias = in_proj_bias.chunk(3, 0);
  const torch::Tensor q = torch::linear(query, w[0], bias[0]).reshape({b, nq, h, k}).transpose(1, 2);
  const torch::Tensor kk = torch::linear(key_value, w[1], bias[1]).reshape({b, nk, h, k}).transpose(1, 2);
  const torch::Tensor v = torch::linear(key_value, w[2], bias[2]).reshape({b, nk, h, k}).transpose(1, 2);
  const torch::Tensor out = vggt::Attend(q, kk, v, chunk_bytes);
  return out_proj(out.transpose(1, 2).reshape({b, nq, d}));
}

SpatialCrossAttentionImpl::SpatialCrossAttentionImpl(int64_t dim, int64_t heads, const torch::TensorOptions& opts) {
  norm_q = register_module("norm_q", LayerNorm(dim, kFusionEps, true, opts));
  norm_kv = register_module("norm_kv", LayerNorm(dim, kFusionEps, true, opts));
  attn = register_module("attn", MultiheadAttention(dim, heads, opts));
}

torch::Tensor SpatialCrossAttentionImpl::forward(const torch::Tensor& visual, const torch::Tensor& spatial,
                                                 int64_t chunk_bytes) {
  return attn(norm_q(visual), norm_kv(spatial), chunk_bytes) + visual;
}

FusionImpl::FusionImpl(const MagmaConfig& c, const torch::TensorOptions& opts) {
  visual_adapter = register_module("visual_adapter", Adapter(c.vggt_dim, c.dec_dim, false, opts));
  spatial_adapter = register_module("spatial_adapter", Adapter(c.salad_dim, c.dec_dim, false, opts));
  cross_attn = register_module("cross_attn", SpatialCrossAttention(c.dec_dim, c.dec_heads, opts));
  geometry_adapter = register_module("geometry_adapter", Adapter(c.dec_dim, c.dec_dim, true, opts));
  pose_adapter = register_module("pose_adapter", Adapter(c.vggt_dim, c.dec_dim, false, opts));
  pose_pos_embed =
      register_parameter("pose_pos_embed", vggt::EmptyParam({1, c.num_pose_tokens, c.dec_dim}, opts), false);
}

FusedTokens FusionImpl::forward(const torch::Tensor& visual, const torch::Tensor& geometry,
                                const torch::Tensor& spatial, const torch::Tensor& pose, int64_t chunk_bytes) {
  FusedTokens f;
  f.visual = cross_attn(visual_adapter(visual), spatial_adapter(spatial), chunk_bytes);
  f.geometry = geometry_adapter(geometry);
  f.pose = pose_adapter(pose) + pose_pos_embed;
  return f;
}

LinearPts3dImpl::LinearPts3dImpl(int64_t dim, int64_t p, const torch::TensorOptions& opts) : patch(p) {
  proj = register_module("proj", Linear(dim, 4 * p * p, true, opts));
}

std::pair<torch::Tensor, torch::Tensor> LinearPts3dImpl::forward(const torch::Tensor& tokens, int64_t res) {
  const int64_t v = tokens.size(0), g = res / patch;
  torch::Tensor feat = proj(tokens).transpose(-1, -2).reshape({v, -1, g, g});
  torch::Tensor fmap = torch::pixel_shuffle(feat, patch).permute({0, 2, 3, 1});  // [V, res, res, 4]
  torch::Tensor xyz = fmap.narrow(-1, 0, 3);
  torch::Tensor d = xyz.norm(2, -1, true);
  return {xyz / d.clamp_min(1e-8) * torch::expm1(d), 1 + fmap.select(-1, 3).exp()};
}

PoseHeadImpl::PoseHeadImpl(const MagmaConfig& c, const torch::TensorOptions& opts) {
  in_proj = register_module("in_proj", Linear(c.dec_dim, c.pose_head.dim_in, true, opts));
  camera_head = register_module("camera_head", vggt_omega::CameraHead(c.pose_head.dim_in, opts));
}

torch::Tensor PoseHeadImpl::forward(const torch::Tensor& pose_tokens, int64_t chunk_bytes) {
  const torch::Tensor x = in_proj(pose_tokens.to(torch::kFloat32));  // [V, n, dim_in]
  return camera_head(x, x.size(1), chunk_bytes);
}

MagmaModelImpl::MagmaModelImpl(const MagmaConfig& config, const torch::TensorOptions& opts) : config_(config) {
  config_.Check();
  const MagmaConfig& c = config_;
  patch_embed = register_module("patch_embed", std::make_shared<torch::nn::Module>());
  patch_embed_proj = patch_embed->register_module("proj", Conv2d(3, c.enc_dim, c.patch, c.patch, 0, true, opts));
  enc_norm = register_module("enc_norm", LayerNorm(c.enc_dim, kDecoderEps, true, opts));
  decoder_embed = register_module("decoder_embed", Linear(c.enc_dim, c.dec_dim, true, opts));
  mv_dec_blocks1 = register_module("mv_dec_blocks1", torch::nn::ModuleList());
  mv_dec_blocks2 = register_module("mv_dec_blocks2", torch::nn::ModuleList());
  for (int i = 0; i < c.dec_depth; ++i) {
    blocks1.push_back(DecoderBlock(c.dec_dim, c.dec_heads, opts));
    mv_dec_blocks1->push_back(blocks1.back());
  }
  for (int i = 0; i < c.dec_depth; ++i) {
    blocks2.push_back(DecoderBlock(c.dec_dim, c.dec_heads, opts));
    mv_dec_blocks2->push_back(blocks2.back());
  }
  dec_norm = register_module("dec_norm", LayerNorm(c.dec_dim, kDecoderEps, true, opts));
  downstream_head1 = register_module("downstream_head1", LinearPts3d(c.dec_dim, c.patch, opts));
  downstream_head2 = register_module("downstream_head2", LinearPts3d(c.dec_dim, c.patch, opts));
  void_pe_token = register_parameter("void_pe_token", vggt::EmptyParam({1, 1, c.dec_dim}, opts), false);
  ponit_embedder = register_module("ponit_embedder", Conv2d(3, c.dec_dim, c.patch, c.patch, 0, true, opts));
  fusion = register_module("fusion", Fusion(c, opts));
  pose_head = register_module("pose_head", PoseHead(c, opts));
}

MagmaOutput MagmaModelImpl::forward(const MagmaInputs& in, int64_t chunk_bytes) {
  const MagmaConfig& c = config_;
  const int64_t res = c.l2w_res, n = c.num_pose_tokens, grid = c.num_tokens();
  RequireShape(in.ref_pts, "ref_pts", {-1, res, res, 3});
  RequireShape(in.src_pts, "src_pts", {-1, res, res, 3});
  const int64_t r = in.ref_pts.size(0), s = in.src_pts.size(0), views = r + s;
  MAGIST3R_REQUIRE(r >= 1 && s >= 1, "MAGMA needs at least one reference and one new view, got ", r,
                   " references and ", s, " new views");
  RequireShape(in.vggt_tokens, "vggt_tokens", {views, grid, c.vggt_dim});
  RequireShape(in.pose_tokens, "pose_tokens", {views, n, c.vggt_dim});
  RequireShape(in.salad_tokens, "salad_tokens", {views, grid, c.salad_dim});
  const auto dev = in.ref_pts.device();
  auto f32 = [&](const torch::Tensor& t) { return t.to(dev, torch::kFloat32); };

  // Geometry tokens: a patch convolution of every view's points.
  const torch::Tensor pts = torch::cat({f32(in.ref_pts), f32(in.src_pts)}, 0).permute({0, 3, 1, 2});
  const torch::Tensor geo_tokens = ponit_embedder(pts).flatten(2).transpose(1, 2);  // [V, grid, D]
  const FusedTokens f = fusion(f32(in.vggt_tokens), geo_tokens, f32(in.salad_tokens), f32(in.pose_tokens), chunk_bytes);
  const torch::Tensor x = torch::cat({f.pose, f.visual}, 1);  // [V, n + grid, D]
  // Geometry is added to the grid tokens (not the pose tokens) before every block.
  const torch::Tensor geo = torch::cat({f.geometry.new_zeros({views, n, c.dec_dim}), f.geometry}, 1);
  const torch::Tensor ref_geo = geo.narrow(0, 0, r), src_geo = geo.narrow(0, r, s);

  const torch::Tensor positions =
      torch::stack({torch::arange(grid, torch::TensorOptions().dtype(torch::kInt64).device(dev)).div(c.l2w_grid, "floor"),
                    torch::arange(grid, torch::TensorOptions().dtype(torch::kInt64).device(dev)).remainder(c.l2w_grid)},
                   -1)
          .unsqueeze(0);  // [1, grid, 2] (row, column)
  const RopeTables rope =
      vggt::MakeRopeTables(positions, c.dec_dim / c.dec_heads, kRopeBase, torch::kFloat32, c.l2w_grid);

  torch::Tensor refs = x.narrow(0, 0, r), srcs = x.narrow(0, r, s);
  for (int i = 0; i < c.dec_depth; ++i) {
    const torch::Tensor ref_in = refs + ref_geo, src_in = srcs + src_geo;
    refs = blocks1[i](ref_in, src_in, rope, n, /*mask_pose=*/true, chunk_bytes);
    srcs = blocks2[i](src_in, ref_in, rope, n, /*mask_pose=*/false, chunk_bytes);
  }
  refs = dec_norm(refs);
  srcs = dec_norm(srcs);

  MagmaOutput out;
  auto [ref_pts, ref_conf] = downstream_head1(refs.narrow(1, n, grid), res);
  auto [src_pts, src_conf] = downstream_head2(srcs.narrow(1, n, grid), res);
  out.pts3d = torch::cat({ref_pts, src_pts}, 0);
  out.conf = torch::cat({ref_conf, src_conf}, 0);
  out.pose_enc = pose_head(torch::cat({refs.narrow(1, 0, n), srcs.narrow(1, 0, n)}, 0), chunk_bytes);
  return out;
}

std::string DetectMagmaPrefix(const SafetensorsFile& file) {
  if (file.Contains("fusion.pose_pos_embed")) return "";
  if (file.Contains("w.fusion.pose_pos_embed")) return "w.";
  ThrowError(file.path(),
             " does not look like MAGMA weights: no tensor 'fusion.pose_pos_embed' (nor 'w.fusion.pose_pos_embed'). ",
             MagmaWeightsHelp());
}

void LoadMagmaWeights(MagmaModelImpl& model, const SafetensorsFile& file, const std::string& prefix) {
  vggt::LoadWeights(model, file, prefix, "MAGMA", MagmaWeightsHelp(), {"enc_blocks."});
}

void RandomizeMagmaWeights(MagmaModelImpl& model, uint64_t seed) {
  vggt::RandomizeWeights(model, seed);
  vggt_omega::InitBiasMasks(model);  // the camera head's K-masked qkv biases
}

}  // namespace magist3r::magma
