#include "magist3r/nn/magma/magma_backbones.h"

#include <filesystem>

#include <torch/torch.h>

#include "magist3r/io/safetensors.h"
#include "magist3r/nn/magma/backbone_tails.h"
#include "magist3r/nn/salad/salad_model.h"
#include "magist3r/nn/salad/salad_runner.h"
#include "magist3r/nn/salad/salad_weights.h"
#include "magist3r/nn/torch_runtime.h"
#include "magist3r/nn/vggt/vggt_model.h"
#include "magist3r/nn/vggt/weights.h"
#include "magist3r/nn/vggt_omega/vggt_omega_model.h"
#include "magist3r/nn/vggt_omega/vggt_omega_runner.h"
#include "magist3r/util/check.h"
#include "magist3r/util/timer.h"

namespace magist3r {

torch::Tensor magma::TokensToGrid(const torch::Tensor& tokens, int64_t h, int64_t w, int64_t out) {
  const int64_t n = tokens.size(0), c = tokens.size(2);
  torch::Tensor grid = tokens.transpose(1, 2).reshape({n, c, h, w});
  if (h != out || w != out) {
    grid = (h > out || w > out) ? at::_upsample_bilinear2d_aa(grid, {out, out}, false, c10::nullopt, c10::nullopt)
                                : at::upsample_bilinear2d(grid, {out, out}, false, c10::nullopt, c10::nullopt);
  }
  return grid.flatten(2).transpose(1, 2).contiguous();
}

namespace {

using magma::TokensToGrid;

namespace F = torch::nn::functional;

// backbones.resize_maps: [N, H, W] or [N, H, W, 3] to size x size.
torch::Tensor ResizeMaps(const torch::Tensor& x, int64_t size, bool nearest) {
  const bool squeeze = x.dim() == 3;
  torch::Tensor t = squeeze ? x.unsqueeze(1) : x.permute({0, 3, 1, 2});
  if (t.size(2) != size || t.size(3) != size) {
    t = nearest ? at::upsample_nearest2d(t, {size, size}, c10::nullopt, c10::nullopt)
                : at::_upsample_bilinear2d_aa(t, {size, size}, false, c10::nullopt, c10::nullopt);
  }
  return squeeze ? t.select(1, 0).contiguous() : t.permute({0, 2, 3, 1}).contiguous();
}

std::vector<float> Flat(const torch::Tensor& t) {
  const torch::Tensor c = t.detach().to(torch::kCPU, torch::kFloat32).contiguous();
  return std::vector<float>(c.data_ptr<float>(), c.data_ptr<float>() + c.numel());
}

}  // namespace

void MagmaBackbonesOptions::Check() const {
  MAGIST3R_REQUIRE(!vggt_omega_weights.empty(), "no VGGT-Omega weights given (option --vggt-omega-weights FILE). ",
                   VggtOmegaWeightsHelp());
  MAGIST3R_REQUIRE(!salad_weights.empty(), "no SALAD weights given (option --salad-weights FILE). ",
                   SaladWeightsHelp());
  MAGIST3R_REQUIRE(l2w_res >= 1 && l2w_grid >= 1, "MAGMA sizes must be positive");
  MAGIST3R_REQUIRE(num_threads >= 0 && num_threads <= 1024, "--threads must be in [0, 1024], got ", num_threads);
  MAGIST3R_REQUIRE(tail_vggt_omega_blocks >= 0 && tail_salad_blocks >= 0,
                   "the number of backbone blocks to train must be >= 0, got ", tail_vggt_omega_blocks, " and ",
                   tail_salad_blocks);
}

struct MagmaBackbones::Impl {
  MagmaBackbonesOptions options;
  torch::Device device{torch::kCPU};
  vggt_omega::VggtOmegaModel omega{nullptr};
  salad::SaladModel salad{nullptr};
};

MagmaBackbones::MagmaBackbones() : impl_(std::make_unique<Impl>()) {}
MagmaBackbones::~MagmaBackbones() = default;

std::unique_ptr<MagmaBackbones> MagmaBackbones::Create(const MagmaBackbonesOptions& o) {
  o.Check();
  std::unique_ptr<MagmaBackbones> b(new MagmaBackbones());
  Impl& impl = *b->impl_;
  impl.options = o;
  impl.device = nn::OpenDevice(o.device, o.num_threads);
  const auto opts = torch::TensorOptions().dtype(torch::kFloat32).device(impl.device);
  MAGIST3R_REQUIRE(std::filesystem::exists(o.vggt_omega_weights), "VGGT-Omega weights file not found: ",
                   o.vggt_omega_weights, ". ", VggtOmegaWeightsHelp());
  MAGIST3R_REQUIRE(std::filesystem::exists(o.salad_weights), "SALAD weights file not found: ", o.salad_weights, ". ",
                   SaladWeightsHelp());
  auto omega_file = SafetensorsFile::Open(o.vggt_omega_weights);
  const VggtOmegaConfig oc =
      o.vggt_omega_config.empty() ? VggtOmegaConfig{} : VggtOmegaConfig::FromFile(o.vggt_omega_config);
  impl.omega = vggt_omega::VggtOmegaModel(oc, opts);
  impl.omega->eval();
  vggt_omega::LoadWeights(*impl.omega, *omega_file, vggt_omega::DetectWeightPrefix(*omega_file));
  MAGIST3R_REQUIRE(o.tail_vggt_omega_blocks <= oc.depth, "--train-vggt-omega-blocks ", o.tail_vggt_omega_blocks,
                   ": VGGT-Omega's aggregator has ", oc.depth, " blocks");
  auto salad_file = SafetensorsFile::Open(o.salad_weights);
  const SaladConfig sc = o.salad_config.empty() ? SaladConfig{} : SaladConfig::FromFile(o.salad_config);
  const std::string prefix = salad::DetectSaladPrefix(*salad_file);
  impl.salad = salad::SaladModel(sc, salad::ReadAggregatorSizes(*salad_file, prefix), opts);
  impl.salad->eval();
  vggt::LoadWeights(*impl.salad, *salad_file, prefix, "SALAD", SaladWeightsHelp());
  MAGIST3R_REQUIRE(o.tail_salad_blocks <= sc.depth, "--train-salad-blocks ", o.tail_salad_blocks,
                   ": SALAD's DINOv2 has ", sc.depth, " blocks");
  return b;
}

BackboneFeatures MagmaBackbones::Run(const std::vector<float>& images, int v, int h, int w) {
  const Impl& impl = *impl_;
  MAGIST3R_REQUIRE(v >= 1 && h >= 1 && w >= 1 && images.size() == static_cast<std::size_t>(v) * 3 * h * w,
                   "backbones: images must be [V, 3, H, W], got ", images.size(), " values for [", v, ", 3, ", h,
                   ", ", w, "]");
  torch::NoGradGuard no_grad;
  Timer timer;
  const torch::Tensor x =
      nn::ToDevice(torch::from_blob(const_cast<float*>(images.data()), {v, 3, h, w}, torch::kFloat32), impl.device);
  vggt_omega::ForwardOptions fo;
  fo.frames_chunk_size = impl.options.frames_chunk_size;
  fo.attention_chunk_bytes = static_cast<int64_t>(impl.options.attention_chunk_mib) << 20;
  const int vggt_tail = impl.options.tail_vggt_omega_blocks, salad_tail = impl.options.tail_salad_blocks;
  if (vggt_tail > 0) fo.capture_before_block = impl.omega->config().depth - vggt_tail;
  const vggt_omega::Output out = impl_->omega->forward(x, fo);
  MAGIST3R_REQUIRE(out.depth.defined() && out.pose_enc.defined(),
                   "backbones: the VGGT-Omega configuration has no camera or dense head");
  const int64_t res = impl.options.l2w_res, grid = impl.options.l2w_grid, p = impl.omega->config().patch_size;
  // depth_to_cam_points and cam_points_to_world.
  const torch::Tensor depth = out.depth.select(-1, 0);  // [V, H, W]
  const auto f32 = depth.options();
  const torch::Tensor ys = torch::arange(h, f32).view({1, h, 1}), xs = torch::arange(w, f32).view({1, 1, w});
  const torch::Tensor K = out.intrinsic;
  auto col = [&](int64_t r, int64_t c) { return K.select(1, r).select(1, c).view({v, 1, 1}); };
  const torch::Tensor cam =
      torch::stack({(xs - col(0, 2)) / col(0, 0) * depth, (ys - col(1, 2)) / col(1, 1) * depth, depth}, -1);
  const torch::Tensor R = out.extrinsic.narrow(2, 0, 3), t = out.extrinsic.select(2, 3);
  const torch::Tensor world = torch::einsum("nij,nhwj->nhwi", {R.transpose(1, 2), cam - t.view({v, 1, 1, 3})});
  torch::Tensor w2c = torch::zeros({v, 4, 4}, f32);
  w2c.narrow(1, 0, 3).copy_(out.extrinsic);
  w2c.select(1, 3).select(1, 3).fill_(1.0);
  const torch::Tensor c2w = torch::linalg::inv(w2c.to(torch::kFloat64));

  const int salad_depth = static_cast<int>(impl.salad->backbone->model->block_list.size());
  const salad::SaladOutput s = impl_->salad->forward(x, salad_tail > 0 ? salad_depth - salad_tail : -1);
  BackboneFeatures f;
  f.num_frames = v;
  f.res = static_cast<int>(res);
  f.grid = static_cast<int>(grid);
  f.vggt_dim = static_cast<int>(out.patch_tokens.size(2));
  f.num_pose_tokens = static_cast<int>(out.camera_and_register_tokens.size(1));
  f.salad_dim = static_cast<int>(s.patch_tokens.size(2));
  f.descriptor_dim = static_cast<int>(s.descriptor.size(1));
  f.vggt_tokens = Flat(TokensToGrid(out.patch_tokens, h / p, w / p, grid));
  f.pose_tokens = Flat(out.camera_and_register_tokens);
  f.cam_points = Flat(ResizeMaps(cam, res, /*nearest=*/true));
  f.world_points = Flat(ResizeMaps(world, res, /*nearest=*/true));
  f.depth_conf = Flat(ResizeMaps(out.depth_conf, res, /*nearest=*/false));
  const torch::Tensor c2w_cpu = c2w.to(torch::kCPU).contiguous();
  f.c2w.assign(c2w_cpu.data_ptr<double>(), c2w_cpu.data_ptr<double>() + c2w_cpu.numel());
  f.pose_enc = Flat(out.pose_enc);
  f.intrinsics = Flat(vggt::PoseEncodingToExtrinsicIntrinsic(out.pose_enc, res, res).second);
  f.salad_tokens = Flat(TokensToGrid(s.patch_tokens, s.grid_h, s.grid_w, grid));
  f.descriptor = Flat(s.descriptor);
  f.patch_h = static_cast<int>(h / p);
  f.patch_w = static_cast<int>(w / p);
  f.salad_grid_h = static_cast<int>(s.grid_h);
  f.salad_grid_w = static_cast<int>(s.grid_w);
  if (vggt_tail > 0) f.vggt_pre_tail = Flat(out.pre_tail);
  if (salad_tail > 0) f.salad_pre_tail = Flat(s.pre_tail);
  f.seconds = timer.Seconds();
  return f;
}

}  // namespace magist3r
