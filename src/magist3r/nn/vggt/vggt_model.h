// The whole VGGT network (torch; internal to src/magist3r/nn). Parameter names
// are the released state_dict names ("aggregator.patch_embed.blocks.0.attn.qkv.weight", ...).
// Inference only, one sequence of S frames at a time (batch size 1).
#pragma once

#include <map>
#include <vector>

#include <torch/torch.h>

#include "magist3r/nn/vggt/aggregator.h"
#include "magist3r/nn/vggt/camera_head.h"
#include "magist3r/nn/vggt/dpt_head.h"
#include "magist3r/nn/vggt/vggt_config.h"

namespace magist3r::vggt {

struct ForwardOptions {
  // Keep every aggregator layer in VggtOutput::layers (for parity checks);
  // otherwise only the layers the heads read are kept.
  bool keep_all_layers = false;
  // Frames per DPT-head chunk (0 = all at once).
  int64_t frames_chunk_size = 8;
  // Budget for attention scores in bytes (queries are chunked to fit).
  int64_t attention_chunk_bytes = 256LL << 20;
  // On CUDA: run the aggregator under bf16 autocast (heads stay float32).
  bool cuda_bf16_autocast = true;
  // The same on the CPU (off: the reference's float32), for checking the bf16
  // path against the reference run under CPU autocast.
  bool cpu_bf16_autocast = false;
  bool run_depth = true;
  bool run_points = true;
};

struct VggtOutput {
  std::vector<torch::Tensor> pose_enc_list;  // each [S, 9], one per camera-head iteration
  torch::Tensor pose_enc;                    // [S, 9] last iteration
  torch::Tensor depth;                       // [S, H, W, 1]
  torch::Tensor depth_conf;                  // [S, H, W]
  torch::Tensor world_points;                // [S, H, W, 3]
  torch::Tensor world_points_conf;           // [S, H, W]
  torch::Tensor extrinsic;                   // [S, 3, 4] cam_from_world
  torch::Tensor intrinsic;                   // [S, 3, 3]
  std::map<int, torch::Tensor> layers;       // aggregator layers [S, P, 2C]
  int64_t patch_start_idx = 0;
};

class VggtModelImpl : public torch::nn::Module {
 public:
  VggtModelImpl(const VggtConfig& config, const torch::TensorOptions& opts);
  // images [S, 3, H, W] in [0, 1]; H and W multiples of the patch size.
  VggtOutput forward(const torch::Tensor& images, const ForwardOptions& options);
  const VggtConfig& config() const { return config_; }

  Aggregator aggregator{nullptr};
  CameraHead camera_head{nullptr};
  DptHead depth_head{nullptr}, point_head{nullptr};

 private:
  VggtConfig config_;
};
TORCH_MODULE(VggtModel);

// Pose encoding [S, 9] (T, quaternion xyzw, fov_h, fov_w) to extrinsic
// [S, 3, 4] (cam_from_world, OpenCV) and intrinsic [S, 3, 3] (principal point
// at the image centre) for an h x w image.
std::pair<torch::Tensor, torch::Tensor> PoseEncodingToExtrinsicIntrinsic(const torch::Tensor& pose_enc,
                                                                         int64_t h, int64_t w);

// Depth [S, H, W] or [S, H, W, 1] unprojected with the cameras to world
// points [S, H, W, 3] (reference: unproject_depth_map_to_point_map).
torch::Tensor UnprojectDepth(const torch::Tensor& depth, const torch::Tensor& extrinsic,
                             const torch::Tensor& intrinsic);

}  // namespace magist3r::vggt
