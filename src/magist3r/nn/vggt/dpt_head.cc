#include "magist3r/nn/vggt/dpt_head.h"

#include <cmath>

#include "magist3r/util/check.h"

namespace magist3r::vggt {
namespace {

namespace F = torch::nn::functional;

torch::Tensor ResizeBilinear(const torch::Tensor& x, int64_t h, int64_t w) {
  return F::interpolate(x, F::InterpolateFuncOptions()
                               .size(std::vector<int64_t>{h, w})
                               .mode(torch::kBilinear)
                               .align_corners(true));
}

// make_sincos_pos_embed of the reference, in double, returned as float.
torch::Tensor SinCos(int64_t d, const torch::Tensor& pos, double omega0) {
  const auto f64 = torch::TensorOptions().dtype(torch::kFloat64).device(pos.device());
  torch::Tensor omega = torch::arange(d / 2, f64) / (d / 2.0);
  omega = 1.0 / torch::pow(omega0, omega);
  torch::Tensor out = torch::outer(pos.reshape({-1}).to(torch::kFloat64), omega);
  return torch::cat({out.sin(), out.cos()}, 1).to(torch::kFloat32);
}

}  // namespace

torch::Tensor DptPositionEmbedding(int64_t c, int64_t gh, int64_t gw, double aspect,
                                   const torch::TensorOptions& opts) {
  const double diag = std::sqrt(aspect * aspect + 1.0);
  const double span_x = aspect / diag, span_y = 1.0 / diag;
  const double left_x = -span_x * (gw - 1) / gw, right_x = span_x * (gw - 1) / gw;
  const double top_y = -span_y * (gh - 1) / gh, bottom_y = span_y * (gh - 1) / gh;
  const auto f32 = opts.dtype(torch::kFloat32);
  torch::Tensor xs = torch::linspace(left_x, right_x, gw, f32);
  torch::Tensor ys = torch::linspace(top_y, bottom_y, gh, f32);
  torch::Tensor uu = xs.view({1, gw}).expand({gh, gw});
  torch::Tensor vv = ys.view({gh, 1}).expand({gh, gw});
  torch::Tensor emb = torch::cat({SinCos(c / 2, uu, 100.0), SinCos(c / 2, vv, 100.0)}, -1);  // (gh*gw, c)
  emb = emb.view({gh, gw, c}) * 0.1;
  return emb.permute({2, 0, 1}).unsqueeze(0);
}

ResidualConvUnitImpl::ResidualConvUnitImpl(int64_t f, const torch::TensorOptions& opts) {
  conv1 = register_module("conv1", Conv2d(f, f, 3, 1, 1, true, opts));
  conv2 = register_module("conv2", Conv2d(f, f, 3, 1, 1, true, opts));
}

torch::Tensor ResidualConvUnitImpl::forward(const torch::Tensor& x) {
  // The reference uses nn.ReLU(inplace=True) on its input, so the skip
  // connection adds relu(x), not x.
  torch::Tensor rx = torch::relu(x);
  torch::Tensor out = conv2(torch::relu(conv1(rx)));
  return out + rx;
}

FeatureFusionBlockImpl::FeatureFusionBlockImpl(int64_t f, bool has_residual, const torch::TensorOptions& opts) {
  out_conv = register_module("out_conv", Conv2d(f, f, 1, 1, 0, true, opts));
  if (has_residual) resConfUnit1 = register_module("resConfUnit1", ResidualConvUnit(f, opts));
  resConfUnit2 = register_module("resConfUnit2", ResidualConvUnit(f, opts));
}

torch::Tensor FeatureFusionBlockImpl::forward(const torch::Tensor& x0, const torch::Tensor& x1,
                                              std::vector<int64_t> size) {
  torch::Tensor out = x0;
  if (!resConfUnit1.is_empty()) out = out + resConfUnit1(x1);
  out = resConfUnit2(out);
  if (size.empty()) size = {out.size(2) * 2, out.size(3) * 2};
  out = ResizeBilinear(out, size[0], size[1]);
  return out_conv(out);
}

DptHeadImpl::DptHeadImpl(const VggtConfig& c, int64_t output_dim, DptActivation activation,
                         const torch::TensorOptions& opts)
    : layer_idx_(c.dpt_intermediate_layer_idx), patch_size_(c.patch_size), activation_(activation) {
  const int64_t dim = 2 * c.embed_dim;
  const auto& oc = c.dpt_out_channels;
  const int64_t features = c.dpt_features;
  norm = register_module("norm", LayerNorm(dim, 1e-5, true, opts));
  projects = register_module("projects", torch::nn::ModuleList());
  for (int i = 0; i < 4; ++i) {
    Conv2d p(dim, oc[i], 1, 1, 0, true, opts);
    projects->push_back(p);
    project_list.push_back(p);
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
    layer_rn[i] = Conv2d(oc[i], features, 3, 1, 1, /*bias=*/false, opts);
    scratch->register_module("layer" + std::to_string(i + 1) + "_rn", layer_rn[i]);
  }
  for (int i = 0; i < 4; ++i) {
    refinenet[i] = FeatureFusionBlock(features, /*has_residual=*/i != 3, opts);
    scratch->register_module("refinenet" + std::to_string(i + 1), refinenet[i]);
  }
  output_conv1 = Conv2d(features, features / 2, 3, 1, 1, true, opts);
  scratch->register_module("output_conv1", output_conv1);
  auto conv2 = torch::nn::ModuleList();
  output_conv2_0 = Conv2d(features / 2, 32, 3, 1, 1, true, opts);
  output_conv2_2 = Conv2d(32, output_dim, 1, 1, 0, true, opts);
  conv2->push_back(output_conv2_0);
  conv2->push_back(torch::nn::ReLU());
  conv2->push_back(output_conv2_2);
  scratch->register_module("output_conv2", conv2);
}

std::pair<torch::Tensor, torch::Tensor> DptHeadImpl::ForwardChunk(const std::map<int, torch::Tensor>& layers,
                                                                  int64_t patch_start_idx, int64_t s0,
                                                                  int64_t s1, int64_t h, int64_t w) {
  const int64_t n = s1 - s0;
  const int64_t ph = h / patch_size_, pw = w / patch_size_;
  const double aspect = static_cast<double>(w) / static_cast<double>(h);
  torch::Tensor feats[4];
  for (int i = 0; i < 4; ++i) {
    auto it = layers.find(layer_idx_[i]);
    MAGIST3R_CHECK(it != layers.end(), "aggregator layer ", layer_idx_[i], " was not kept");
    const torch::Tensor& tokens = it->second;
    torch::Tensor x = tokens.narrow(0, s0, n).narrow(1, patch_start_idx, tokens.size(1) - patch_start_idx);
    x = norm(x.to(torch::kFloat32));
    x = x.permute({0, 2, 1}).reshape({n, x.size(-1), ph, pw});
    x = project_list[i](x);
    x = x + DptPositionEmbedding(x.size(1), ph, pw, aspect, x.options());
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
  torch::Tensor out = refinenet[3]->forward(l4, torch::Tensor(), {l3.size(2), l3.size(3)});
  out = refinenet[2]->forward(out, l3, {l2.size(2), l2.size(3)});
  out = refinenet[1]->forward(out, l2, {l1.size(2), l1.size(3)});
  out = refinenet[0]->forward(out, l1, {});
  out = output_conv1(out);
  out = ResizeBilinear(out, ph * patch_size_, pw * patch_size_);
  out = out + DptPositionEmbedding(out.size(1), out.size(2), out.size(3), aspect, out.options());
  out = output_conv2_2(torch::relu(output_conv2_0(out)));
  torch::Tensor fmap = out.permute({0, 2, 3, 1});
  const int64_t ch = fmap.size(-1);
  torch::Tensor xyz = fmap.narrow(-1, 0, ch - 1);
  torch::Tensor conf = 1 + fmap.select(-1, ch - 1).exp();
  torch::Tensor pred;
  if (activation_ == DptActivation::kExp) {
    pred = xyz.exp();
  } else {
    pred = torch::sign(xyz) * torch::expm1(xyz.abs());
  }
  return {pred.contiguous(), conf.contiguous()};
}

std::pair<torch::Tensor, torch::Tensor> DptHeadImpl::forward(const std::map<int, torch::Tensor>& layers,
                                                             int64_t patch_start_idx, int64_t h, int64_t w,
                                                             int64_t frames_chunk_size) {
  const int64_t s = layers.begin()->second.size(0);
  const int64_t chunk = frames_chunk_size > 0 ? frames_chunk_size : s;
  std::vector<torch::Tensor> preds, confs;
  for (int64_t s0 = 0; s0 < s; s0 += chunk) {
    auto [p, c] = ForwardChunk(layers, patch_start_idx, s0, std::min(s, s0 + chunk), h, w);
    preds.push_back(p);
    confs.push_back(c);
  }
  if (preds.size() == 1) return {preds[0], confs[0]};
  return {torch::cat(preds, 0), torch::cat(confs, 0)};
}

}  // namespace magist3r::vggt
