// The VGGT-Omega network behind a torch-free API (the command line; later the
// `vggt-omega` point-map source). Weights come from a safetensors file (the
// MAGiSt3R release's vggt_omega_1b_416_reproduce.pt converted with
// scripts/convert_vggt_omega_checkpoint.py); loading is strict.
//
//   VggtOmegaRunnerOptions options;
//   options.weights = "vggt_omega_1b.safetensors";
//   auto runner = VggtOmegaRunner::Create(options);
//   std::vector<VggtTensor> out = runner->RunRaw(images, S, H, W);  // [S,3,H,W] in [0,1]
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "magist3r/nn/vggt/vggt_runner.h"  // VggtTensor
#include "magist3r/nn/vggt_omega/vggt_omega_config.h"
#include "magist3r/nn/vggt_omega/vggt_omega_preprocess.h"

namespace magist3r {

struct VggtOmegaRunnerOptions {
  // Safetensors weights (required unless random_weights); a parity-vector file
  // whose tensors are named "w.<name>" is accepted too.
  std::string weights;
  // JSON configuration; empty = the released VGGT-Omega 1B.
  std::string config;
  std::string device = "cpu";  // "cpu", "cuda", "cuda:1"
  int frames_chunk_size = 8;   // frames per dense-head chunk (0 = all)
  int attention_chunk_mib = 256;
  int num_threads = 0;  // torch intra-op threads (0 = torch's default)
  bool random_weights = false;  // benchmarks only
  // On CUDA, the aggregator under bf16 autocast and the heads in float32, as
  // the reference runs (false: float32 throughout).
  bool cuda_bf16_autocast = true;

  void Check() const;
};

class VggtOmegaRunner {
 public:
  // Throws magist3r::Error with VggtOmegaWeightsHelp() when the weights file
  // is missing, and a list of the mismatching tensors when it does not fit.
  static std::unique_ptr<VggtOmegaRunner> Create(const VggtOmegaRunnerOptions& options);
  ~VggtOmegaRunner();

  // images [S, 3, H, W] in [0, 1] (H, W multiples of the patch size). Returns,
  // with the reference's shapes: pose_enc [S, 9], depth [S, H, W, 1],
  // depth_conf [S, H, W], camera_and_register_tokens [S, 1 + R, 2C],
  // patch_tokens [S, h*w, 2C] (final layer), extrinsic [S, 3, 4] (camera from
  // world), intrinsic [S, 3, 3]. Without a camera / dense head (config), its
  // outputs are left out.
  // `windows` > 1: the frames are that many windows of frames / windows
  // frames each (several agents' windows in one forward pass), each window
  // attending only to its own frames; the outputs in the same order.
  std::vector<VggtTensor> RunRaw(const std::vector<float>& images, int frames, int height, int width,
                                 int windows = 1);

  const VggtOmegaConfig& config() const;
  std::string device() const;
  std::int64_t num_parameters() const;

 private:
  VggtOmegaRunner();
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

std::string VggtOmegaWeightsHelp();

}  // namespace magist3r
