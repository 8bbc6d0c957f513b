// The SALAD place-recognition network's configuration (torch-free).
//
// SALAD (Izquierdo and Civera, "Optimal Transport Aggregation for Visual Place
// Recognition", reference serizba/salad) is a DINOv2 backbone whose final
// tokens are aggregated by optimal transport (log-domain Sinkhorn with a
// dustbin) into one L2-normalised global descriptor. The MAGiSt3R pipeline
// (ZoranGong/magist3r, magist3r/backbones.py, SaladWrapper) runs it on images
// resized to 322x322 and uses both the descriptor (place recognition) and the
// backbone's patch tokens (MAGMA's "spatial tokens").
//
// The backbone's sizes come from this configuration (defaults: DINOv2
// ViT-B/14, as the released dino_salad checkpoints); the aggregator's sizes are
// read from the weights, as the reference wrapper does. A JSON file (a bare
// object, or one with a "config" object like data/salad/parity/dev.json)
// overrides any field; unknown keys are errors.
#pragma once

#include <string>

namespace magist3r {

struct SaladConfig {
  // Nominal image size of DINOv2 (the position-embedding grid is img_size / patch_size).
  int img_size = 518;
  // Patch size in pixels.
  int patch_size = 14;
  // Token width C of the backbone (768 for ViT-B).
  int embed_dim = 768;
  // Transformer blocks of the backbone.
  int depth = 12;
  // Attention heads of the backbone.
  int num_heads = 12;
  // MLP hidden width / token width.
  double mlp_ratio = 4.0;
  // Images are resized to resolution x resolution (bilinear, antialias) before
  // normalisation; a multiple of patch_size.
  int resolution = 322;

  // Throws magist3r::Error naming the bad field.
  void Check() const;
  static SaladConfig FromJsonText(const std::string& text, const std::string& source);
  static SaladConfig FromFile(const std::string& path);
  std::string ToJson() const;
};

// The aggregator's sizes, as read from the weights.
struct SaladAggregatorSizes {
  int num_channels = 768;   // d: token width of the backbone
  int num_clusters = 64;    // m
  int cluster_dim = 128;    // l
  int token_dim = 256;      // g: global scene token
  int hidden = 512;         // width of the score, cluster and token MLPs
  int descriptor_dim() const { return num_clusters * cluster_dim + token_dim; }
};

}  // namespace magist3r
