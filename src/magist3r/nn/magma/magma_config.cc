#include "magist3r/nn/magma/magma_config.h"

#include <utility>

#include <nlohmann/json.hpp>

#include "magist3r/nn/config_json.h"
#include "magist3r/util/check.h"

namespace magist3r {

void MagmaConfig::Check() const {
  // Sizes are bounded before anything is allocated.
  const std::pair<const char*, int> kBounded[] = {
      {"patch", patch},         {"enc_dim", enc_dim},       {"dec_dim", dec_dim},
      {"dec_depth", dec_depth}, {"dec_heads", dec_heads},   {"l2w_res", l2w_res},
      {"l2w_grid", l2w_grid},   {"num_pose_tokens", num_pose_tokens},
      {"vggt_dim", vggt_dim},   {"salad_dim", salad_dim},   {"pose_head.dim_in", pose_head.dim_in}};
  for (const auto& [name, value] : kBounded)
    MAGIST3R_REQUIRE(value >= 1 && value <= 8192, "MAGMA config field ", name, " must be in [1, 8192], got ", value);
  MAGIST3R_REQUIRE(dec_depth <= 128 && dec_heads <= 128 && num_pose_tokens <= 1024 && patch <= 64,
                   "MAGMA config: dec_depth and dec_heads must be <= 128, num_pose_tokens <= 1024, patch <= 64");
  MAGIST3R_REQUIRE(l2w_res == l2w_grid * patch, "MAGMA config: l2w_res (", l2w_res, ") must be l2w_grid (", l2w_grid,
                   ") times patch (", patch, "): the point maps are cut into an l2w_grid x l2w_grid token grid");
  MAGIST3R_REQUIRE(dec_dim % dec_heads == 0, "MAGMA config: dec_dim (", dec_dim, ") must be a multiple of dec_heads (",
                   dec_heads, ")");
  MAGIST3R_REQUIRE((dec_dim / dec_heads) % 4 == 0, "MAGMA config: the head width dec_dim / dec_heads (",
                   dec_dim / dec_heads, ") must be a multiple of 4 (2D RoPE rotates pairs in each half)");
  MAGIST3R_REQUIRE(pose_head.dim_in % 16 == 0, "MAGMA config field pose_head.dim_in (", pose_head.dim_in,
                   ") must be a multiple of 16 (the camera head's 16 heads)");
}

MagmaConfig MagmaConfig::FromJsonText(const std::string& text, const std::string& source) {
  const nlohmann::json j = nn::ParseConfigObject(text, source, "MAGMA");
  MagmaConfig c;
  std::pair<const char*, int*> fields[] = {
      {"patch", &c.patch},         {"enc_dim", &c.enc_dim},     {"dec_dim", &c.dec_dim},
      {"dec_depth", &c.dec_depth}, {"dec_heads", &c.dec_heads}, {"l2w_res", &c.l2w_res},
      {"l2w_grid", &c.l2w_grid},   {"num_pose_tokens", &c.num_pose_tokens},
      {"vggt_dim", &c.vggt_dim},   {"salad_dim", &c.salad_dim}};
  for (const auto& [key, value] : j.items()) {
    bool known = false;
    for (auto& [name, out] : fields) {
      if (key == name) {
        *out = nn::ConfigInt(value, key, source);
        known = true;
      }
    }
    if (known) continue;
    if (key == "pose_head") {
      MAGIST3R_REQUIRE(value.is_object(), source, ": config field 'pose_head' must be an object, got ", value.dump());
      for (const auto& [k, v] : value.items()) {
        if (k == "dim_in") {
          c.pose_head.dim_in = nn::ConfigInt(v, "pose_head.dim_in", source);
        } else {
          ThrowError(source, ": unknown MAGMA config field 'pose_head.", k,
                     "' (the camera head of VGGT-Omega takes dim_in only)");
        }
      }
      continue;
    }
    ThrowError(source, ": unknown MAGMA config field '", key,
               "' (known: patch, enc_dim, dec_dim, dec_depth, dec_heads, l2w_res, l2w_grid, num_pose_tokens, "
               "vggt_dim, salad_dim, pose_head)");
  }
  try {
    c.Check();
  } catch (const Error& e) {
    ThrowError(source, ": ", e.what());
  }
  return c;
}

MagmaConfig MagmaConfig::FromFile(const std::string& path) {
  return FromJsonText(nn::ReadConfigFile(path, "MAGMA"), path);
}

std::string MagmaConfig::ToJson() const {
  const nlohmann::json j = {{"patch", patch},
                            {"enc_dim", enc_dim},
                            {"dec_dim", dec_dim},
                            {"dec_depth", dec_depth},
                            {"dec_heads", dec_heads},
                            {"l2w_res", l2w_res},
                            {"l2w_grid", l2w_grid},
                            {"num_pose_tokens", num_pose_tokens},
                            {"vggt_dim", vggt_dim},
                            {"salad_dim", salad_dim},
                            {"pose_head", {{"dim_in", pose_head.dim_in}}}};
  return j.dump();
}

}  // namespace magist3r
