#include "magist3r/nn/salad/salad_model.h"

#include <cmath>

#include "magist3r/util/check.h"

namespace magist3r::salad {
namespace {

// F.normalize(x, p=2, dim): x / max(||x||, 1e-12).
torch::Tensor L2Normalize(const torch::Tensor& x, int64_t dim) {
  return x / x.norm(2, dim, /*keepdim=*/true).clamp_min(1e-12);
}

}  // namespace

SaladBackboneImpl::SaladBackboneImpl(const SaladConfig& c, const torch::TensorOptions& opts) {
  model = register_module("model", vggt::DinoV2(c.img_size, c.patch_size, c.embed_dim, c.depth, c.num_heads,
                                                c.mlp_ratio, /*num_registers=*/0, opts));
  // facebookresearch/dinov2 hub models: interpolate_antialias=False, interpolate_offset=0.1.
  model->interpolate_antialias = false;
  model->interpolate_offset = 0.1;
}

PointwiseMlpImpl::PointwiseMlpImpl(int64_t in, int64_t hidden, int64_t out, const torch::TensorOptions& opts) {
  first = register_module("0", vggt::Conv2d(in, hidden, 1, 1, 0, true, opts));
  last = register_module("3", vggt::Conv2d(hidden, out, 1, 1, 0, true, opts));
}

torch::Tensor PointwiseMlpImpl::forward(const torch::Tensor& x) { return last(torch::relu(first(x))); }

TokenMlpImpl::TokenMlpImpl(int64_t in, int64_t hidden, int64_t out, const torch::TensorOptions& opts) {
  first = register_module("0", vggt::Linear(in, hidden, true, opts));
  last = register_module("2", vggt::Linear(hidden, out, true, opts));
}

torch::Tensor TokenMlpImpl::forward(const torch::Tensor& x) { return last(torch::relu(first(x))); }

torch::Tensor SinkhornLogPlan(const torch::Tensor& scores, const torch::Tensor& dustbin, int iterations) {
  const int64_t b = scores.size(0), m = scores.size(1), n = scores.size(2);
  MAGIST3R_CHECK(n > m, "SALAD needs more tokens (", n, ") than clusters (", m, ")");
  // The scores with a dustbin row, then uniform marginals of total mass 1
  // over (n + m): each of the m + 1 rows gets 1 / (n + m), the dustbin row
  // (n - m) times that; each column 1 / (n + m).
  torch::Tensor cost = torch::cat({scores, dustbin.reshape({1, 1, 1}).expand({b, 1, n}).to(scores.dtype())}, 1);
  const torch::TensorOptions opts = scores.options();
  // Computed as the reference does, in the scores' precision.
  const torch::Tensor norm = -torch::full({}, std::log(static_cast<double>(n + m)), opts);
  torch::Tensor log_a = norm.expand({m + 1}).clone();
  log_a[m] = log_a[m] + std::log(static_cast<double>(n - m));
  torch::Tensor log_b = norm.expand({n});
  torch::Tensor u = torch::zeros({b, m + 1}, opts), v = torch::zeros({b, n}, opts);
  for (int it = 0; it < iterations; ++it) {
    u = log_a.unsqueeze(0) - torch::logsumexp(cost + v.unsqueeze(1), 2);
    v = log_b.unsqueeze(0) - torch::logsumexp(cost + u.unsqueeze(2), 1);
  }
  return cost + u.unsqueeze(2) + v.unsqueeze(1) - norm;
}

SaladAggregatorImpl::SaladAggregatorImpl(const SaladAggregatorSizes& s, const torch::TensorOptions& opts)
    : sizes(s) {
  token_features = register_module("token_features", TokenMlp(s.num_channels, s.hidden, s.token_dim, opts));
  cluster_features =
      register_module("cluster_features", PointwiseMlp(s.num_channels, s.hidden, s.cluster_dim, opts));
  score = register_module("score", PointwiseMlp(s.num_channels, s.hidden, s.num_clusters, opts));
  dust_bin = register_parameter("dust_bin", vggt::EmptyParam({}, opts), false);
}

torch::Tensor SaladAggregatorImpl::forward(const torch::Tensor& features, const torch::Tensor& token) {
  torch::Tensor f = cluster_features(features).flatten(2);  // [B, l, n]
  torch::Tensor p = score(features).flatten(2);             // [B, m, n]
  torch::Tensor t = token_features(token);                  // [B, g]
  p = torch::exp(SinkhornLogPlan(p, dust_bin, 3)).narrow(1, 0, sizes.num_clusters);  // dustbin dropped
  // sum over tokens of f[b, c, i] * p[b, k, i] -> [B, l, m]
  torch::Tensor agg = torch::bmm(f, p.transpose(1, 2));
  torch::Tensor desc = torch::cat({L2Normalize(t, -1), L2Normalize(agg, 1).flatten(1)}, -1);
  return L2Normalize(desc, -1);
}

SaladModelImpl::SaladModelImpl(const SaladConfig& c, const SaladAggregatorSizes& s,
                               const torch::TensorOptions& opts)
    : config(c) {
  MAGIST3R_REQUIRE(s.num_channels == c.embed_dim, "the SALAD aggregator reads ", s.num_channels,
                   "-wide tokens but the backbone's embed_dim is ", c.embed_dim, " (is the --config right?)");
  backbone = register_module("backbone", SaladBackbone(c, opts));
  aggregator = register_module("aggregator", SaladAggregator(s, opts));
}

torch::Tensor SaladModelImpl::Preprocess(const torch::Tensor& images) const {
  MAGIST3R_CHECK(images.dim() == 4 && images.size(1) == 3, "SALAD images must be [N, 3, H, W]");
  const int64_t r = config.resolution;
  torch::Tensor x = images.to(torch::kFloat32);
  if (x.size(2) != r || x.size(3) != r) {
    // F.interpolate(size=(r, r), mode="bilinear", align_corners=False, antialias=True)
    x = at::_upsample_bilinear2d_aa(x, {r, r}, /*align_corners=*/false, c10::nullopt, c10::nullopt);
  }
  const torch::Tensor mean = torch::tensor({0.485f, 0.456f, 0.406f}, x.options()).view({1, 3, 1, 1});
  const torch::Tensor std = torch::tensor({0.229f, 0.224f, 0.225f}, x.options()).view({1, 3, 1, 1});
  return (x - mean) / std;
}

SaladOutput SaladModelImpl::ForwardNormalized(const torch::Tensor& x, int64_t attention_chunk_bytes,
                                              int capture_before_block) {
  const int64_t p = config.patch_size;
  MAGIST3R_CHECK(x.dim() == 4 && x.size(2) % p == 0 && x.size(3) % p == 0,
                 "SALAD input must be [N, 3, H, W] with H, W multiples of ", p);
  vggt::AttentionContext ctx;
  ctx.chunk_bytes = attention_chunk_bytes;
  SaladOutput out;
  torch::Tensor tokens = backbone->model->ForwardTokens(x, ctx, capture_before_block, &out.pre_tail);  // [N, 1 + h*w, C]
  out.grid_h = x.size(2) / p;
  out.grid_w = x.size(3) / p;
  const int64_t n = x.size(0), c = tokens.size(2);
  out.cls_token = tokens.select(1, 0);
  out.patch_tokens = tokens.narrow(1, 1, out.grid_h * out.grid_w);
  // [N, h*w, C] -> [N, C, h, w] as the reference's reshape/permute.
  torch::Tensor features = out.patch_tokens.reshape({n, out.grid_h, out.grid_w, c}).permute({0, 3, 1, 2});
  out.descriptor = L2Normalize(aggregator(features, out.cls_token).to(torch::kFloat32), -1);
  return out;
}

}  // namespace magist3r::salad
