// Training the backbones' last blocks with MAGMA (MagmaTrainOptions::
// train_vggt_omega_blocks / train_salad_blocks; internal to src/magist3r/nn).
//
// VGGT-Omega and SALAD are loaded from their checkpoints; everything stays
// frozen but the last k blocks of VGGT-Omega's aggregator (each with its
// frame and its inter-frame attention) and the last k blocks of SALAD's
// DINOv2 with the final norm that follows them (as SALAD itself is trained:
// serizba/salad, models/backbones/dinov2.py, num_trainable_blocks). MAGMA's
// tokens are recomputed at every step from the tokens that enter those
// blocks, which every training sample keeps (BackboneFeatures::*_pre_tail):
// the references and the new views are the two VGGT-Omega forward passes
// that made them, so the tail's inter-frame attention sees what it saw at
// inference. The point maps MAGMA registers stay those of the frozen model
// (the simulated source for magma-tiny; VGGT-Omega's heads read earlier
// layers too).
#pragma once

#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include <torch/torch.h>

#include "magist3r/io/safetensors.h"
#include "magist3r/nn/magma/magma_trainer.h"
#include "magist3r/nn/salad/salad_model.h"
#include "magist3r/nn/vggt_omega/vggt_omega_model.h"

namespace magist3r::magma {

// backbones.tokens_to_grid of the release: [N, h*w, C] -> [N, out*out, C]
// (bilinear, antialiased when shrinking). Differentiable.
torch::Tensor TokensToGrid(const torch::Tensor& tokens, int64_t h, int64_t w, int64_t out);

// MAGMA's token inputs of one sample: [V, grid^2, 2C], [V, 1 + R, 2C], [V, grid^2, Cs].
// A tensor is undefined where that backbone is not trained (the sample's
// stored tokens are used).
struct TailTokens {
  torch::Tensor vggt, pose, salad;
};

class BackboneTails {
 public:
  // Throws magist3r::Error naming the option when k exceeds a backbone's
  // depth or the weights cannot be read. `grid` is MAGMA's token grid.
  BackboneTails(const MagmaTrainOptions& options, int64_t grid, const torch::Device& device);

  bool enabled() const { return vggt_blocks_ > 0 || salad_blocks_ > 0; }
  // The trained parameters: "vggt_omega.<state_dict name>", "salad.<name>".
  const std::vector<std::pair<std::string, torch::Tensor>>& parameters() const { return params_; }
  // "vggt_omega_blocks=K salad_blocks=K" (checkpoint metadata); kNone for
  // frozen backbones (and checkpoints written before the option).
  std::string Describe() const;
  static constexpr const char* kNone = "vggt_omega_blocks=0 salad_blocks=0";
  // Throws naming the sample's origin when its pre-tail tokens do not fit.
  void Check(const MagmaTrainSample& s) const;
  TailTokens Forward(const MagmaTrainSample& s);
  // The whole backbones, under their checkpoints' names, with the trained
  // blocks: they load wherever the released files do (--vggt-omega-weights,
  // --salad-weights).
  void SaveBackbones(const std::string& vggt_omega_path, const std::string& salad_path) const;

 private:
  int vggt_blocks_ = 0, salad_blocks_ = 0;
  int64_t grid_ = 14, chunk_bytes_ = 256LL << 20;
  vggt_omega::VggtOmegaModel omega_{nullptr};
  salad::SaladModel salad_{nullptr};
  std::vector<std::pair<std::string, torch::Tensor>> params_;
};

}  // namespace magist3r::magma
