#include "magist3r/nn/salad/salad_config.h"

#include <cmath>
#include <cstdint>
#include <fstream>
#include <sstream>

#include <nlohmann/json.hpp>

#include "magist3r/util/check.h"

namespace magist3r {
namespace {

int ReadInt(const nlohmann::json& v, const std::string& key, const std::string& source) {
  MAGIST3R_REQUIRE(v.is_number_integer(), source, ": config field '", key,
                   "' has the wrong type: must be an integer, got ", v.dump());
  MAGIST3R_REQUIRE(!v.is_number_unsigned() || v.get<std::uint64_t>() <= (1u << 20), source, ": config field '",
                   key, "' is out of range, got ", v.dump());
  const long long x = v.get<long long>();
  MAGIST3R_REQUIRE(x >= -(1 << 20) && x <= (1 << 20), source, ": config field '", key, "' is out of range, got ",
                   v.dump());
  return static_cast<int>(x);
}

}  // namespace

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
  nlohmann::json doc;
  try {
    doc = nlohmann::json::parse(text);
  } catch (const nlohmann::json::exception& e) {
    ThrowError(source, ": not valid JSON (", e.what(), ")");
  }
  MAGIST3R_REQUIRE(doc.is_object(), source, ": the SALAD config must be a JSON object");
  const nlohmann::json& j = doc.contains("config") ? doc.at("config") : doc;
  MAGIST3R_REQUIRE(j.is_object(), source, ": 'config' must be a JSON object");
  SaladConfig c;
  for (const auto& [key, value] : j.items()) {
    if (key == "img_size") c.img_size = ReadInt(value, key, source);
    else if (key == "patch_size") c.patch_size = ReadInt(value, key, source);
    else if (key == "embed_dim") c.embed_dim = ReadInt(value, key, source);
    else if (key == "depth") c.depth = ReadInt(value, key, source);
    else if (key == "num_heads") c.num_heads = ReadInt(value, key, source);
    else if (key == "resolution") c.resolution = ReadInt(value, key, source);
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
  std::ifstream in(path);
  MAGIST3R_REQUIRE(in.good(), "cannot read SALAD config ", path);
  std::stringstream ss;
  ss << in.rdbuf();
  return FromJsonText(ss.str(), path);
}

std::string SaladConfig::ToJson() const {
  nlohmann::json j = {{"img_size", img_size},   {"patch_size", patch_size}, {"embed_dim", embed_dim},
                      {"depth", depth},         {"num_heads", num_heads},   {"mlp_ratio", mlp_ratio},
                      {"resolution", resolution}};
  return j.dump();
}

}  // namespace magist3r
