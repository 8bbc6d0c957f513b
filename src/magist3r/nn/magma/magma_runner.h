// MAGMA (the learned merger of MAGiSt3R) behind a torch-free API. Weights come
// from a safetensors file: the release's magist3r.pth converted once with
// scripts/convert_magma_checkpoint.py. Loading is strict, by the checkpoint's
// names; the configuration (MagmaConfig) defaults to the released model.
//
//   MagmaRunnerOptions options;
//   options.weights = "magist3r.safetensors";
//   auto magma = MagmaRunner::Create(options);
//   MagmaResult r = magma->Run(input);  // R references, then S new views
//   r.pts3d  // [R + S, 224, 224, 3]: all in the primary reference's frame
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "magist3r/nn/magma/magma_config.h"

namespace magist3r {

struct MagmaRunnerOptions {
  // Safetensors weights (required unless random_weights); a parity-vector file
  // ("w.<name>") is accepted too.
  std::string weights;
  // JSON configuration; empty = the released model.
  std::string config;
  // Torch device: "cpu", "cuda", "cuda:N".
  std::string device = "cpu";
  // Intra-op threads for torch (0 = torch's default).
  int num_threads = 0;
  // Benchmarks and the pipeline's tests without a checkpoint: deterministic
  // random weights (N(0, 0.02), zero biases, unit norms) from this seed.
  bool random_weights = false;
  std::uint64_t seed = 0;

  // Throws magist3r::Error naming the bad option.
  void Check() const;
};

// One merge: R references and S new views (references first in the token arrays).
struct MagmaInput {
  int num_refs = 0, num_new = 0;
  std::vector<float> ref_pts;       // [R, res, res, 3] primary reference's frame, normalised
  std::vector<float> src_pts;       // [S, res, res, 3] camera frame, each view normalised
  std::vector<float> vggt_tokens;   // [R + S, grid^2, vggt_dim]
  std::vector<float> pose_tokens;   // [R + S, num_pose_tokens, vggt_dim]
  std::vector<float> salad_tokens;  // [R + S, grid^2, salad_dim]
};

struct MagmaResult {
  int num_views = 0, res = 0;
  std::vector<float> pts3d;     // [V, res, res, 3]: references' pts3d, then the new views' pts3d_in_other_view
  std::vector<float> conf;      // [V, res, res], >= 1
  std::vector<float> pose_enc;  // [V, 9]: translation, quaternion (xyzw), fov_h, fov_w
  double seconds = 0;           // network time
};

class MagmaRunner {
 public:
  static std::unique_ptr<MagmaRunner> Create(const MagmaRunnerOptions& options);
  ~MagmaRunner();

  // Throws magist3r::Error naming the input whose size is wrong.
  MagmaResult Run(const MagmaInput& input);

  const MagmaConfig& config() const;
  std::string device() const;
  std::int64_t num_parameters() const;

 private:
  MagmaRunner();
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// Where to get the released checkpoint and how to convert it.
std::string MagmaWeightsHelp();

}  // namespace magist3r
