#include "magist3r/nn/vggt/vggt_model.h"

#include <numeric>

#include <torch/version.h>

#include "magist3r/nn/torch_runtime.h"
#include "magist3r/util/check.h"

namespace magist3r::vggt {
namespace {

// bf16 autocast on CUDA for the scope (LibTorch >= 2.0); no-op elsewhere.
class CudaAutocastScope {
 public:
#if TORCH_VERSION_MAJOR >= 2
  explicit CudaAutocastScope(bool enable) : scope_(enable, /*cuda=*/true) {}

 private:
  nn::Bf16Autocast scope_;
#else
  explicit CudaAutocastScope(bool) {}
#endif
};

}  // namespace

VggtModelImpl::VggtModelImpl(const VggtConfig& config, const torch::TensorOptions& opts) : config_(config) {
  config_.Check();
  aggregator = register_module("aggregator", Aggregator(config_, opts));
  camera_head = register_module("camera_head", CameraHead(config_, opts));
  depth_head = register_module("depth_head", DptHead(config_, 2, DptActivation::kExp, opts));
  point_head = register_module("point_head", DptHead(config_, 4, DptActivation::kInvLog, opts));
}

VggtOutput VggtModelImpl::forward(const torch::Tensor& images, const ForwardOptions& options) {
  torch::NoGradGuard no_grad;
  MAGIST3R_REQUIRE(images.dim() == 4 && images.size(1) == 3, "VGGT input must be [S, 3, H, W], got ",
                   images.sizes());
  const int64_t h = images.size(2), w = images.size(3);
  MAGIST3R_REQUIRE(h % config_.patch_size == 0 && w % config_.patch_size == 0,
                   "VGGT input height and width must be multiples of ", config_.patch_size, ", got ", h,
                   "x", w);
  std::vector<int> keep = config_.UsedLayers();
  if (options.keep_all_layers) {
    keep.resize(config_.depth);
    std::iota(keep.begin(), keep.end(), 0);
  }
  VggtOutput out;
  out.patch_start_idx = aggregator->patch_start_idx();
  {
    CudaAutocastScope autocast(options.cuda_bf16_autocast && images.is_cuda());
    nn::Bf16Autocast cpu_autocast(options.cpu_bf16_autocast && !images.is_cuda(), /*cuda=*/false);
    out.layers = aggregator(images, keep, options.attention_chunk_bytes);
  }
  // Heads in float32.
  for (auto& [i, t] : out.layers) t = t.to(torch::kFloat32);
  out.pose_enc_list = camera_head(out.layers.at(config_.depth - 1), config_.camera_iterations);
  out.pose_enc = out.pose_enc_list.back();
  if (options.run_depth) {
    auto [d, c] = depth_head(out.layers, out.patch_start_idx, h, w, options.frames_chunk_size);
    out.depth = d;
    out.depth_conf = c;
  }
  if (options.run_points) {
    auto [p, c] = point_head(out.layers, out.patch_start_idx, h, w, options.frames_chunk_size);
    out.world_points = p;
    out.world_points_conf = c;
  }
  std::tie(out.extrinsic, out.intrinsic) = PoseEncodingToExtrinsicIntrinsic(out.pose_enc, h, w);
  return out;
}

std::pair<torch::Tensor, torch::Tensor> PoseEncodingToExtrinsicIntrinsic(const torch::Tensor& pose_enc,
                                                                         int64_t h, int64_t w) {
  torch::Tensor t = pose_enc.narrow(-1, 0, 3);
  torch::Tensor q = pose_enc.narrow(-1, 3, 4);
  torch::Tensor fov_h = pose_enc.select(-1, 7), fov_w = pose_enc.select(-1, 8);
  // quat_to_mat, quaternion xyzw (scalar last).
  torch::Tensor i = q.select(-1, 0), j = q.select(-1, 1), k = q.select(-1, 2), r = q.select(-1, 3);
  torch::Tensor two_s = 2.0 / (q * q).sum(-1);
  torch::Tensor rot = torch::stack({1 - two_s * (j * j + k * k), two_s * (i * j - k * r), two_s * (i * k + j * r),
                                    two_s * (i * j + k * r), 1 - two_s * (i * i + k * k), two_s * (j * k - i * r),
                                    two_s * (i * k - j * r), two_s * (j * k + i * r), 1 - two_s * (i * i + j * j)},
                                   -1);
  rot = rot.reshape({pose_enc.size(0), 3, 3});
  torch::Tensor extrinsic = torch::cat({rot, t.unsqueeze(-1)}, -1);
  torch::Tensor fy = (h / 2.0) / torch::tan(fov_h / 2.0);
  torch::Tensor fx = (w / 2.0) / torch::tan(fov_w / 2.0);
  torch::Tensor intrinsic = torch::zeros({pose_enc.size(0), 3, 3}, pose_enc.options());
  intrinsic.select(1, 0).select(1, 0).copy_(fx);
  intrinsic.select(1, 1).select(1, 1).copy_(fy);
  intrinsic.select(1, 0).select(1, 2).fill_(w / 2.0);
  intrinsic.select(1, 1).select(1, 2).fill_(h / 2.0);
  intrinsic.select(1, 2).select(1, 2).fill_(1.0);
  return {extrinsic, intrinsic};
}

torch::Tensor UnprojectDepth(const torch::Tensor& depth_in, const torch::Tensor& extrinsic,
                             const torch::Tensor& intrinsic) {
  torch::Tensor depth = depth_in.dim() == 4 ? depth_in.squeeze(-1) : depth_in;
  const int64_t s = depth.size(0), h = depth.size(1), w = depth.size(2);
  const auto f64 = depth.options().dtype(torch::kFloat64);
  torch::Tensor d = depth.to(torch::kFloat64);
  torch::Tensor k = intrinsic.to(torch::kFloat64);
  torch::Tensor e = extrinsic.to(torch::kFloat64);
  torch::Tensor u = torch::arange(w, f64).view({1, 1, w});
  torch::Tensor v = torch::arange(h, f64).view({1, h, 1});
  auto kk = [&](int r, int c) { return k.select(1, r).select(1, c).view({s, 1, 1}); };
  torch::Tensor x = (u - kk(0, 2)) * d / kk(0, 0);
  torch::Tensor y = (v - kk(1, 2)) * d / kk(1, 1);
  torch::Tensor cam = torch::stack({x, y, d}, -1).to(torch::kFloat32).to(torch::kFloat64);  // (S,H,W,3)
  torch::Tensor rot = e.narrow(2, 0, 3);                                                   // (S,3,3)
  torch::Tensor t = e.select(2, 3);                                                        // (S,3)
  // world = R^T (cam - t) = cam R + (-R^T t)
  torch::Tensor world_t = -torch::bmm(rot.transpose(1, 2), t.unsqueeze(-1)).squeeze(-1);  // (S,3)
  torch::Tensor world = torch::matmul(cam.view({s, h * w, 3}), rot) + world_t.unsqueeze(1);
  return world.view({s, h, w, 3}).to(torch::kFloat32);
}

}  // namespace magist3r::vggt
