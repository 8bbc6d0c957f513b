// Training MAGMA (the part the MAGiSt3R authors did not release), behind a
// torch-free API. The losses are the paper's (section 3.2, "Training Loss"):
//
//   L = w_reg L_reg + w_pose L_pose + w_geo L_geo        (paper: 1, 1, 0.8)
//
// - L_reg, DUSt3R's confidence-aware regression in the global frame (the
//   primary reference's camera): predicted points X of every view divided by
//   their mean distance z, ground truth X^ by its own ẑ, both over the pixels M
//   with ground truth; mean over M of C ||X / z - X^ / ẑ|| - beta log C.
// - L_pose: per view the Euclidean norm of pose encoding minus ground truth
//   ([translation / ẑ, quaternion xyzw with w >= 0, fov_h, fov_w] of the
//   camera-from-global transform, VGGT's encoding), mean over the views.
// - L_geo: two views j (a new view) and k (any other view) drawn per sample
//   and step; pixels of j lifted with the ground-truth depth / ẑ and
//   intrinsics and placed with j's predicted pose, against the pixel of k
//   they land on (ground-truth projection, visible where k's ground-truth
//   depth agrees within 2 %) lifted with k's depth and placed with k's
//   predicted pose: mean Euclidean distance over those pixels (0 when none).
//
// AdamW (torch::optim), linear warm-up then cosine decay to min_lr_ratio,
// gradient-norm clipping. A batch is a sum over its samples (MAGMA runs one
// merge at a time) divided by the batch size. Everything random is a
// function of (seed, step, sample): a resumed run takes the same next step.
// Checkpoints are safetensors: "model.<name>" (the checkpoint's names),
// "optim.<name>.exp_avg" / ".exp_avg_sq" / ".step", metadata step, seed and
// the configuration. Weights-only files have the release's names and load
// with MagmaRunner.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "magist3r/nn/magma/magma_config.h"
#include "magist3r/nn/magma/magma_runner.h"

namespace magist3r {

// One merge with its ground truth. Inputs as the official pipeline prepares
// them (official/reconstructor.cc); ground truth in the primary reference's
// ground-truth camera frame and the dataset's units (the losses normalise).
struct MagmaTrainSample {
  int num_refs = 0, num_new = 0, res = 0;
  std::vector<float> ref_pts, src_pts, vggt_tokens, pose_tokens, salad_tokens;  // as MagmaInput
  std::vector<float> gt_pts;      // [V, res, res, 3] in the global frame; any value where !gt_valid
  std::vector<std::uint8_t> gt_valid;  // [V, res, res]
  std::vector<float> gt_cam_pts;  // [V, res, res, 3] camera frame (ground-truth depth and intrinsics)
  std::vector<float> gt_c2w;      // [V, 4, 4] camera to global, row-major
  std::vector<float> gt_intrinsics;  // [V, 3, 3] at res x res
  std::string origin;             // for messages: scene, agent, frames
  // Only for training the backbones' last blocks (MagmaTrainOptions::
  // train_*_blocks): the tokens that enter them, the references' forward
  // pass first, then the new views' (MagmaBackbones' *_pre_tail), and the
  // patch grids. Empty otherwise.
  std::vector<float> vggt_pre_tail;   // [V, 1 + R + patch_h * patch_w, C]
  std::vector<float> salad_pre_tail;  // [V, 1 + salad_grid_h * salad_grid_w, Cs]
  int patch_h = 0, patch_w = 0, salad_grid_h = 0, salad_grid_w = 0;

  int num_views() const { return num_refs + num_new; }
  // The merge alone, for MagmaRunner.
  MagmaInput ToMagmaInput() const;
  // Throws magist3r::Error naming the origin and the array whose size is wrong.
  void Check(const MagmaConfig& config) const;
};

struct MagmaLossValues {
  double total = 0, reg = 0, pose = 0, geo = 0;
  double grad_norm = 0;  // before clipping (Step only)
  double lr = 0;         // of the step (Step only)
};

// Data-parallel training (c10d Gloo, nn/data_parallel.h): world_size
// processes, each started with its rank, meet at rank 0's master address.
// Every rank is given the same global batch and computes the samples i with
// i % world_size == rank; the gradients are summed over the ranks before
// clipping and AdamW, so every rank takes the step one process would take on
// the whole batch (up to the order of float sums). Rank 0's initial weights
// are broadcast to the others.
struct MagmaDataParallel {
  int world_size = 1;
  int rank = 0;
  std::string master = "127.0.0.1:29500";  // host:port of rank 0
  double timeout_seconds = 300;
};

// Whether this build has c10d Gloo (Debian's libgloo-dev at build time).
bool MagmaDataParallelAvailable();

struct MagmaTrainOptions {
  std::string config;        // JSON; empty = the released model
  std::string init_weights;  // start from these weights; empty = random init from `seed`
  std::string device = "cpu";
  int num_threads = 0;
  double lr = 1.5e-5;  // the paper's
  double min_lr_ratio = 0.01;
  double weight_decay = 0.05;
  int warmup_steps = 100;
  int total_steps = 1000;  // the cosine schedule's length
  double clip_grad_norm = 1.0;
  double beta = 1.0;  // the paper's
  double w_reg = 1.0, w_pose = 1.0, w_geo = 0.8;
  std::uint64_t seed = 0;
  MagmaDataParallel data_parallel;
  // "off" (float32) or "bf16": MAGMA's forward under LibTorch's autocast in
  // bfloat16 (matrix products in bf16, reductions and norms in float32; on
  // the CPU and on CUDA), the losses and the optimiser in float32. bf16 needs
  // no loss scaling; float16 would, and LibTorch's C++ API has no gradient
  // scaler, so it is not offered.
  std::string mixed_precision = "off";
  // Train the last k blocks of the backbones with MAGMA (0: frozen token
  // providers, the default): VGGT-Omega's aggregator (frame and inter-frame
  // attention of each block), SALAD's DINOv2 (and its final norm). Needs the
  // backbones' weights (and configurations unless the released ones), and
  // samples prepared with MagmaBackbonesOptions::tail_*_blocks of the same k.
  int train_vggt_omega_blocks = 0, train_salad_blocks = 0;
  std::string vggt_omega_weights, vggt_omega_config, salad_weights, salad_config;

  // Throws magist3r::Error naming the bad option.
  void Check() const;
};

class MagmaTrainer {
 public:
  static std::unique_ptr<MagmaTrainer> Create(const MagmaTrainOptions& options);
  // A checkpoint written by SaveCheckpoint: the model, the optimiser state and
  // the step; `options` must have the same configuration (else an error naming
  // the checkpoint). Throws naming the file for a corrupt or foreign file.
  static std::unique_ptr<MagmaTrainer> Resume(const std::string& checkpoint, const MagmaTrainOptions& options);
  ~MagmaTrainer();

  // One optimiser step on the batch; returns its losses (before the step).
  // Data-parallel: the same global batch on every rank (this rank computes
  // its share), the losses those of the whole batch.
  MagmaLossValues Step(const std::vector<const MagmaTrainSample*>& batch);
  // Mean losses without gradients (validation); draws as at step `step()`.
  MagmaLossValues Evaluate(const std::vector<const MagmaTrainSample*>& samples);
  // MAGMA's outputs on one sample (no gradients): pts3d [V,res,res,3], conf
  // [V,res,res], pose_enc [V,9].
  void Predict(const MagmaTrainSample& sample, std::vector<float>* pts3d, std::vector<float>* conf,
               std::vector<float>* pose_enc);
  // The learning rate of step `step` (warm-up, then cosine).
  double LearningRate(int step) const;

  void SaveCheckpoint(const std::string& path) const;
  void SaveWeights(const std::string& path) const;  // the release's names only
  // Whether backbone blocks are trained; then the whole backbones with the
  // trained blocks, under their checkpoints' names (they load as
  // --vggt-omega-weights and --salad-weights do).
  bool TrainsBackbones() const;
  void SaveBackbones(const std::string& vggt_omega_path, const std::string& salad_path) const;
  int step() const;
  const MagmaConfig& config() const;
  std::int64_t num_parameters() const;  // MAGMA's
  std::int64_t num_trained_backbone_parameters() const;

 private:
  MagmaTrainer();
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// The losses of one sample's prediction, for tests against hand-computed
// values: pts3d [V,res,res,3], conf [V,res,res], pose_enc [V,9] as MAGMA's
// outputs; views j, k for the geometric term.
MagmaLossValues MagmaLossesOf(const MagmaTrainSample& sample, const std::vector<float>& pts3d,
                              const std::vector<float>& conf, const std::vector<float>& pose_enc, int j, int k,
                              const MagmaTrainOptions& options);

// VGGT's pose encoding of a camera-from-global transform [4x4 row-major] and
// intrinsics [3x3] of an image of width x height: [t / scale, quaternion xyzw
// (w >= 0), fov_h, fov_w].
std::vector<float> PoseEncodingOf(const double* cam_from_global, const double* intrinsics, int width, int height,
                                  double scale);

}  // namespace magist3r
