#include "magist3r/nn/salad/salad_config.h"

#include <cmath>

#include <nlohmann/json.hpp>

#include "magist3r/nn/config_json.h"
#include "magist3r/util/check.h"

namespace magist3r {

void SaladConfig::Check() const {
  auto bounded = [](const char* name, int value, int lo, int hi) {
    MAGIST3R_REQUIRE(value >= lo && value <= hi, "SALAD config field ", name, " must be in [", lo, ", ", hi,
                     "], got ", value);
  };
  bounded("patch_size", patch_size, 1, 64);
  bounded("img_size", img_size, 1, 4096);
  bounded("embed_dim", embed_dim, 1, 4096);
  bounded("depth", depth, 1, 128);
  bounded("num_heads", num_heads, 1, 128);
  bounded("resolution", resolution, 1, 4096);
  MAGIST3R_REQUIRE(std::isfinite(mlp_ratio) && mlp_ratio > 0 && mlp_ratio <= 64,
                   "SALAD config field mlp_ratio must be in (0, 64], got ", mlp_ratio);
  MAGIST3R_REQUIRE(img_size % patch_size == 0, "SALAD config field img_size (", img_size,
                   ") must be a multiple of patch_size (", patch_size, ")");
  MAGIST3R_REQUIRE(resolution % patch_size == 0, "SALAD config field resolution (", resolution,
                   ") must be a multiple of patch_size (", patch_size, ")");
  MAGIST3R_REQUIRE(embed_dim % num_heads == 0, "SALAD config field embed_dim (", embed_dim,
                   ") must be a multiple of num_heads (", num_heads, ")");
}

SaladConfig SaladConfig::FromJsonText(const std::string& text, const std::string& source) {
  const nlohmann::json j = nn::ParseConfigObject(text, source, "SALAD");
  SaladConfig c;
  for (const auto& [key, value] : j.items()) {
    if (key == "img_size") c.img_size = nn::ConfigInt(value, key, source);
    else if (key == "patch_size") c.patch_size = nn::ConfigInt(value, key, source);
    else if (key == "embed_dim") c.embed_dim = nn::ConfigInt(value, key, source);
    else if (key == "depth") c.depth = nn::ConfigInt(value, key, source);
    else if (key == "num_heads") c.num_heads = nn::ConfigInt(value, key, source);
    else if (key == "resolution") c.resolution = nn::ConfigInt(value, key, source);
    else if (key == "mlp_ratio") {
      MAGIST3R_REQUIRE(value.is_number(), source, ": config field 'mlp_ratio' must be a number, got ", value.dump());
      c.mlp_ratio = value.get<double>();
    } else {
      ThrowError(source, ": unknown SALAD config field '", key,
                 "' (known: img_size, patch_size, embed_dim, depth, num_heads, mlp_ratio, resolution; the "
                 "aggregator's sizes come from the weights)");
    }
  }
  try {
    c.Check();
  } catch (const Error& e) {
    ThrowError(source, ": ", e.what());
  }
  return c;
}

SaladConfig SaladConfig::FromFile(const std::string& path) {
  return FromJsonText(nn::ReadConfigFile(path, "SALAD"), path);
}

std::string SaladConfig::ToJson() const {
  nlohmann::json j = {{"img_size", img_size},   {"patch_size", patch_size}, {"embed_dim", embed_dim},
                      {"depth", depth},         {"num_heads", num_heads},   {"mlp_ratio", mlp_ratio},
                      {"resolution", resolution}};
  return j.dump();
}

}  // namespace magist3r
