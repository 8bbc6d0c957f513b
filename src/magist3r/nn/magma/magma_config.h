// MAGMA's configuration (torch-free): the module constants of the reference
// (ZoranGong/magist3r at d28279d8: magist3r/__init__.py, model.py, fusion.py,
// pose_head.py), in lower case. A JSON file (a bare object, or one with a
// "config" object like data/magma/parity/dev.json) overrides any field; absent
// keys mean the released model; unknown keys are errors that name the key.
#pragma once

#include <string>

namespace magist3r {

struct MagmaConfig {
  // Patch size of the point embedding and of the point heads (PATCH).
  int patch = 16;
  // Width of the checkpoint's unused image encoder (ENC_DIM): only the
  // shapes of patch_embed, enc_norm and decoder_embed depend on it.
  int enc_dim = 1024;
  // Decoder width, depth and heads (DEC_DIM, DEC_DEPTH, DEC_HEADS).
  int dec_dim = 768;
  int dec_depth = 12;
  int dec_heads = 12;
  // Side of the square input and output maps (L2W_RES) and of the token grid (L2W_GRID).
  int l2w_res = 224;
  int l2w_grid = 14;
  // Camera and register tokens per view (NUM_POSE_TOKENS; VGGT-Omega's 1 + 16).
  int num_pose_tokens = 17;
  // Widths of VGGT-Omega's patch and pose tokens (VGGT_DIM) and of SALAD's backbone tokens (SALAD_DIM).
  int vggt_dim = 2048;
  int salad_dim = 768;
  // The pose head's camera head (VGGT-Omega's CameraHead(dim_in)): the pose
  // tokens are projected from dec_dim to dim_in first ("pose_head": {"dim_in": ...}).
  struct PoseHead {
    int dim_in = 2048;
  } pose_head;

  int num_tokens() const { return l2w_grid * l2w_grid; }
  // Throws magist3r::Error naming the bad field.
  void Check() const;
  static MagmaConfig FromJsonText(const std::string& text, const std::string& source);
  static MagmaConfig FromFile(const std::string& path);
  std::string ToJson() const;
};

}  // namespace magist3r
