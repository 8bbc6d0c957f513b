// The MAGiSt3R release's Backbones (ZoranGong/magist3r d28279d8,
// magist3r/backbones.py) behind a torch-free API: VGGT-Omega and SALAD on a
// window's images, and what MAGMA and the official pipeline read of them, at
// MAGMA's sizes: VGGT-Omega's final patch tokens and SALAD's backbone tokens
// resampled to the l2w grid (bilinear, antialiased when shrinking), its camera
// and register tokens, camera-frame and window-frame points from its depth and
// cameras (nearest-pixel resize to l2w_res), its depth confidence (bilinear,
// antialiased), its cameras as camera-to-window matrices, and SALAD's
// descriptor. Weights: the two converted checkpoints.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

namespace magist3r {

struct MagmaBackbonesOptions {
  std::string vggt_omega_weights, vggt_omega_config;  // config empty: the released 1B
  std::string salad_weights, salad_config;            // config empty: ViT-B/14 at 322 px
  std::string device = "cpu";
  int num_threads = 0;
  int l2w_res = 224, l2w_grid = 14;  // MAGMA's map and token-grid sizes
  int frames_chunk_size = 8;         // VGGT-Omega dense head
  int attention_chunk_mib = 256;
  // > 0: keep the tokens that enter the last k blocks of VGGT-Omega's
  // aggregator (frame and inter-frame attention) and of SALAD's DINOv2, for
  // training those blocks (MagmaTrainOptions::train_*_blocks).
  int tail_vggt_omega_blocks = 0, tail_salad_blocks = 0;

  // Throws magist3r::Error naming the bad option.
  void Check() const;
};

struct BackboneFeatures {
  int num_frames = 0, res = 0, grid = 0, vggt_dim = 0, num_pose_tokens = 0, salad_dim = 0, descriptor_dim = 0;
  std::vector<float> vggt_tokens;   // [V, grid^2, vggt_dim]
  std::vector<float> pose_tokens;   // [V, num_pose_tokens, vggt_dim]
  std::vector<float> cam_points;    // [V, res, res, 3]
  std::vector<float> world_points;  // [V, res, res, 3], the window's frame (its first camera)
  std::vector<float> depth_conf;    // [V, res, res]
  std::vector<double> c2w;          // [V, 4, 4], camera to window frame
  std::vector<float> pose_enc;      // [V, 9]
  std::vector<float> intrinsics;    // [V, 3, 3] from pose_enc at res x res (recon.py's covisibility camera)
  std::vector<float> salad_tokens;  // [V, grid^2, salad_dim]
  std::vector<float> descriptor;    // [V, D], unit norm
  // With tail blocks: the tokens entering them, and the patch grids.
  int patch_h = 0, patch_w = 0, salad_grid_h = 0, salad_grid_w = 0;
  std::vector<float> vggt_pre_tail;   // [V, 1 + R + patch_h * patch_w, C]
  std::vector<float> salad_pre_tail;  // [V, 1 + salad_grid_h * salad_grid_w, Cs]
  double seconds = 0;
};

class MagmaBackbones {
 public:
  static std::unique_ptr<MagmaBackbones> Create(const MagmaBackbonesOptions& options);
  ~MagmaBackbones();
  // images [V, 3, H, W] in [0, 1], H and W multiples of VGGT-Omega's patch
  // (recon.py: the centre square at 416 x 416).
  BackboneFeatures Run(const std::vector<float>& images, int num_frames, int height, int width);

 private:
  MagmaBackbones();
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace magist3r
