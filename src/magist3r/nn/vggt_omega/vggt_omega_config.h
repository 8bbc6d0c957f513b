// The VGGT-Omega network configuration. Torch-free. The JSON keys are the
// argument names of the reference constructors (facebookresearch/vggt-omega):
//   VGGTOmega:   patch_size, embed_dim, enable_camera, enable_depth, enable_alignment
//   Aggregator:  depth, num_heads, mlp_ratio, num_register_tokens,
//                register_attention_block_indices, cached_layer_indices
//   "patch_embed": the DinoVisionTransformer arguments (depth, num_heads, ...)
//   "camera_head": CameraHead (dim_in)
//   "dense_head":  DenseHead (dim_in, patch_size, features, out_channels, intermediate_layer_idx)
// Absent keys mean the released model (VGGTOmega() with the patch embed that
// Aggregator builds); unknown keys are errors naming the key. A file may be a
// bare object or one with a "config" object (like data/vggt_omega/parity/dev.json).
#pragma once

#include <optional>
#include <string>
#include <vector>

namespace magist3r {

struct VggtOmegaPatchEmbedConfig {
  int img_size = 224;  // PatchEmbed's nominal size (no position table depends on it)
  int in_chans = 3;
  // RoPE: either base or min_period + max_period.
  std::optional<double> pos_embed_rope_base = 100.0;
  std::optional<double> pos_embed_rope_min_period;
  std::optional<double> pos_embed_rope_max_period;
  std::string pos_embed_rope_normalize_coords = "max";  // "min", "max", "separate"
  // Training-time coordinate augmentations: accepted, without effect at inference.
  std::optional<double> pos_embed_rope_shift_coords, pos_embed_rope_jitter_coords,
      pos_embed_rope_rescale_coords;
  std::string pos_embed_rope_dtype = "fp32";  // only fp32 is ported
  int depth = 24;
  int num_heads = 16;
  double ffn_ratio = 4.0;
  bool qkv_bias = true;
  double drop_path_rate = 0.0;  // training only
  std::optional<double> layerscale_init = 1.0e-5;  // null or 0: no layer scale (as the reference)
  std::string norm_layer = "layernormbf16";  // "layernorm" (eps 1e-6), "layernormbf16" (1e-5), "rmsnorm"
  std::string ffn_layer = "mlp";             // only "mlp" is ported
  bool ffn_bias = true;
  bool proj_bias = true;
  int n_storage_tokens = 4;
  bool mask_k_bias = true;
  bool untie_cls_and_patch_norms = false;
  bool untie_global_and_local_cls_norm = false;
};

struct VggtOmegaDenseHeadConfig {
  int features = 256;
  std::vector<int> out_channels = {256, 512, 1024, 1024};
  std::vector<int> intermediate_layer_idx = {4, 11, 17, 23};
};

struct VggtOmegaConfig {
  int patch_size = 16;
  int embed_dim = 1024;
  bool enable_camera = true;
  bool enable_depth = true;
  // Aggregator.
  int depth = 24;
  int num_heads = 16;
  double mlp_ratio = 4.0;
  int num_register_tokens = 16;
  std::vector<int> register_attention_block_indices = {2, 6, 9, 14, 20};
  std::vector<int> cached_layer_indices = {4, 11, 17, 23};
  VggtOmegaPatchEmbedConfig patch_embed;
  VggtOmegaDenseHeadConfig dense_head;

  // Camera token + register tokens before the patch tokens of every frame.
  int patch_token_start() const { return 1 + num_register_tokens; }
  // Throws magist3r::Error naming the bad field.
  void Check() const;

  static VggtOmegaConfig FromJsonText(const std::string& text, const std::string& source);
  static VggtOmegaConfig FromFile(const std::string& path);
  // Every field, in the layout FromJsonText reads.
  std::string ToJson() const;
};

}  // namespace magist3r
