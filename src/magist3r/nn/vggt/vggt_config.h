// The VGGT network configuration (sizes, depths, heads, intermediate layers).
// Torch-free. The defaults are the released VGGT-1B model; a JSON file (either a
// bare object or one with a "config" object, like data/vggt/parity/dev.json
// and data/vggt/vggt_1b.json) overrides any field. Unknown keys are errors.
#pragma once

#include <string>
#include <vector>

namespace magist3r {

struct VggtConfig {
  // Nominal image size of the patch embed (the position-embedding grid is img_size / patch_size).
  int img_size = 518;
  // Patch size in pixels; input height and width must be multiples of it.
  int patch_size = 14;
  // Register tokens (in DINOv2 and in the aggregator).
  int num_register_tokens = 4;
  // Token width C of the patch embed and of the aggregator; the heads see 2C.
  int embed_dim = 1024;
  // Number of frame/global attention block pairs of the aggregator.
  int depth = 24;
  // Attention heads of the aggregator blocks.
  int num_heads = 16;
  // Patch embedding: only "dinov2_reg" (DINOv2 ViT with registers) is supported.
  std::string patch_embed = "dinov2_reg";
  // Transformer blocks of the DINOv2 patch embed.
  int patch_embed_depth = 24;
  // Attention heads of the DINOv2 patch embed.
  int patch_embed_num_heads = 16;
  // Transformer blocks of the camera head trunk.
  int camera_trunk_depth = 4;
  // Attention heads of the camera head trunk.
  int camera_num_heads = 16;
  // Refinement iterations of the camera head.
  int camera_iterations = 4;
  // Feature channels of the DPT heads.
  int dpt_features = 256;
  // Channels of the four DPT projections.
  std::vector<int> dpt_out_channels = {256, 512, 1024, 1024};
  // Aggregator layers (0-based) the DPT heads read.
  std::vector<int> dpt_intermediate_layer_idx = {4, 11, 17, 23};
  // RoPE base frequency of the aggregator (<= 0 disables RoPE).
  double rope_freq = 100;
  // LayerNorm on queries and keys in the aggregator blocks.
  bool qk_norm = true;
  // The released checkpoint has a track head; it is not ported. true only
  // means its tensors (track_head.*) are expected in the weights and ignored.
  bool enable_track = false;
  // MLP hidden width / token width in every transformer block.
  double mlp_ratio = 4.0;

  // Throws magist3r::Error naming the bad field.
  void Check() const;
  // The aggregator layers the heads read (DPT layers and the last one), sorted.
  std::vector<int> UsedLayers() const;

  // Parses JSON text; `source` names the file in error messages.
  static VggtConfig FromJsonText(const std::string& text, const std::string& source);
  // Reads a JSON file; throws naming the path when missing or bad.
  static VggtConfig FromFile(const std::string& path);
  std::string ToJson() const;
};

}  // namespace magist3r
