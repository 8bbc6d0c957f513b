// SALAD (place recognition, and the spatial tokens MAGMA reads) behind a
// torch-free API. Weights come from a safetensors file: the released
// checkpoint (`dino_salad_2048_64.ckpt` of the MAGiSt3R release, or
// `dino_salad.ckpt` of serizba/salad) converted once with
// scripts/convert_salad_checkpoint.py. Loading is strict; the aggregator's
// sizes are read from the weights, the backbone's from the configuration.
//
//   SaladRunnerOptions options;
//   options.weights = "dino_salad.safetensors";
//   auto salad = SaladRunner::Create(options);
//   SaladResult r = salad->Run(images, n, height, width);  // [n, 3, H, W] in [0, 1]
//   r.descriptor  // [n, D], unit norm
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "magist3r/nn/salad/salad_config.h"

namespace magist3r {

struct SaladRunnerOptions {
  // Safetensors weights (required unless random_weights); a parity-vector file
  // ("w.<name>") is accepted too.
  std::string weights;
  // JSON configuration of the backbone; empty = DINOv2 ViT-B/14 at 322 px.
  std::string config;
  // Torch device: "cpu", "cuda", "cuda:N".
  std::string device = "cpu";
  // Intra-op threads for torch (0 = torch's default).
  int num_threads = 0;
  // Images per forward pass (0 = all at once).
  int batch_size = 8;
  // Benchmarks only: random weights with these aggregator sizes.
  bool random_weights = false;
  SaladAggregatorSizes random_sizes;

  // Throws magist3r::Error naming the bad option.
  void Check() const;
};

struct SaladResult {
  int num_images = 0;
  int descriptor_dim = 0;
  int grid_h = 0, grid_w = 0, token_dim = 0;
  std::vector<float> descriptor;    // [N, D], row-major
  std::vector<float> patch_tokens;  // [N, grid_h * grid_w, token_dim]
  double seconds = 0;               // network time
};

class SaladRunner {
 public:
  static std::unique_ptr<SaladRunner> Create(const SaladRunnerOptions& options);
  ~SaladRunner();

  // images [N, 3, H, W] in [0, 1], any size (resized to the configured
  // resolution and normalised inside).
  SaladResult Run(const std::vector<float>& images, int num_images, int height, int width);

  const SaladConfig& config() const;
  const SaladAggregatorSizes& aggregator_sizes() const;
  std::string device() const;
  std::int64_t num_parameters() const;

 private:
  SaladRunner();
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// Where to get the released checkpoint and how to convert it.
std::string SaladWeightsHelp();

}  // namespace magist3r
