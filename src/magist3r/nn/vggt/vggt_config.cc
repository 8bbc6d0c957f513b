#include "magist3r/nn/vggt/vggt_config.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <map>
#include <fstream>
#include <set>
#include <sstream>

#include <nlohmann/json.hpp>

#include "magist3r/io/file_utils.h"
#include "magist3r/util/check.h"

namespace magist3r {
namespace {

template <typename T>
void Read(const nlohmann::json& j, const char* key, const std::string& source, T* out) {
  try {
    *out = j.at(key).get<T>();
  } catch (const nlohmann::json::exception& e) {
    ThrowError(source, ": config field '", key, "' has the wrong type (", j.at(key).dump(), ")");
  }
}

// Integers must be integers in the file: 4.5 is an error, not 4.
constexpr long long kMaxConfigInt = 1 << 20;
int ReadInt(const nlohmann::json& v, const char* key, const std::string& source) {
  MAGIST3R_REQUIRE(v.is_number_integer(), source, ": config field '", key,
                   "' has the wrong type: must be an integer, got ", v.dump());
  const long long x = v.is_number_unsigned() ? static_cast<long long>(std::min<std::uint64_t>(
                                                   v.get<std::uint64_t>(), kMaxConfigInt + 1))
                                             : v.get<long long>();
  MAGIST3R_REQUIRE(x >= -kMaxConfigInt && x <= kMaxConfigInt, source, ": config field '", key,
                   "' is out of range, got ", v.dump());
  return static_cast<int>(x);
}
template <>
void Read<int>(const nlohmann::json& j, const char* key, const std::string& source, int* out) {
  *out = ReadInt(j.at(key), key, source);
}
template <>
void Read<std::vector<int>>(const nlohmann::json& j, const char* key, const std::string& source,
                            std::vector<int>* out) {
  const nlohmann::json& v = j.at(key);
  MAGIST3R_REQUIRE(v.is_array() && v.size() <= 64, source, ": config field '", key,
                   "' must be a list of integers, got ", v.dump());
  out->clear();
  for (const auto& e : v) out->push_back(ReadInt(e, key, source));
}

}  // namespace

void VggtConfig::Check() const {
  // Sizes are bounded before anything is allocated (a config with a huge
  // width must fail here, not in LibTorch).
  const std::pair<const char*, int> kBounded[] = {
      {"img_size", img_size}, {"patch_size", patch_size}, {"num_register_tokens", num_register_tokens},
      {"embed_dim", embed_dim}, {"depth", depth}, {"num_heads", num_heads},
      {"patch_embed_depth", patch_embed_depth}, {"patch_embed_num_heads", patch_embed_num_heads},
      {"camera_trunk_depth", camera_trunk_depth}, {"camera_num_heads", camera_num_heads},
      {"camera_iterations", camera_iterations}, {"dpt_features", dpt_features}};
  const std::map<std::string, int> kMax = {
      {"img_size", 4096}, {"patch_size", 64}, {"num_register_tokens", 64}, {"embed_dim", 4096},
      {"depth", 128}, {"num_heads", 128}, {"patch_embed_depth", 128}, {"patch_embed_num_heads", 128},
      {"camera_trunk_depth", 64}, {"camera_num_heads", 128}, {"camera_iterations", 64},
      {"dpt_features", 2048}};
  for (const auto& [name, value] : kBounded)
    MAGIST3R_REQUIRE(value <= kMax.at(name), "field ", name, " must be at most ", kMax.at(name),
                     ", got ", value);
  for (int c : dpt_out_channels)
    MAGIST3R_REQUIRE(c <= 4096, "field dpt_out_channels entries must be at most 4096, got ", c);
  MAGIST3R_REQUIRE(std::isfinite(rope_freq) && std::abs(rope_freq) <= 1e9, "field rope_freq must be finite, got ", rope_freq);
  MAGIST3R_REQUIRE(std::isfinite(mlp_ratio) && mlp_ratio <= 64, "field mlp_ratio must be in (0, 64], got ", mlp_ratio);
  MAGIST3R_REQUIRE(patch_size > 0, "field patch_size must be positive, got ", patch_size);
  MAGIST3R_REQUIRE(img_size > 0 && img_size % patch_size == 0,
                   "field img_size must be a positive multiple of patch_size, got ", img_size);
  MAGIST3R_REQUIRE(num_register_tokens >= 0, "field num_register_tokens must be >= 0");
  MAGIST3R_REQUIRE(embed_dim > 0, "field embed_dim must be positive");
  MAGIST3R_REQUIRE(depth > 0, "field depth must be positive");
  MAGIST3R_REQUIRE(num_heads > 0 && embed_dim % num_heads == 0,
                   "field num_heads must divide embed_dim (", embed_dim, "), got ", num_heads);
  MAGIST3R_REQUIRE(rope_freq <= 0 || (embed_dim / num_heads) % 4 == 0,
                   "field num_heads: the head width must be a multiple of 4 for 2D RoPE");
  MAGIST3R_REQUIRE(patch_embed == "dinov2_reg", "field patch_embed must be \"dinov2_reg\", got \"",
                   patch_embed, "\"");
  MAGIST3R_REQUIRE(patch_embed_depth > 0, "field patch_embed_depth must be positive");
  MAGIST3R_REQUIRE(patch_embed_num_heads > 0 && embed_dim % patch_embed_num_heads == 0,
                   "field patch_embed_num_heads must divide embed_dim");
  MAGIST3R_REQUIRE(camera_trunk_depth > 0, "field camera_trunk_depth must be positive");
  MAGIST3R_REQUIRE(camera_num_heads > 0 && (2 * embed_dim) % camera_num_heads == 0,
                   "field camera_num_heads must divide 2 * embed_dim");
  MAGIST3R_REQUIRE(camera_iterations > 0, "field camera_iterations must be positive");
  MAGIST3R_REQUIRE(dpt_features > 0 && dpt_features % 4 == 0,
                   "field dpt_features must be a positive multiple of 4");
  MAGIST3R_REQUIRE(dpt_out_channels.size() == 4, "field dpt_out_channels needs 4 entries, got ",
                   dpt_out_channels.size());
  for (int c : dpt_out_channels)
    MAGIST3R_REQUIRE(c > 0 && c % 4 == 0, "field dpt_out_channels entries must be positive multiples of 4");
  MAGIST3R_REQUIRE(dpt_intermediate_layer_idx.size() == 4,
                   "field dpt_intermediate_layer_idx needs 4 entries, got ",
                   dpt_intermediate_layer_idx.size());
  for (int l : dpt_intermediate_layer_idx)
    MAGIST3R_REQUIRE(l >= 0 && l < depth, "field dpt_intermediate_layer_idx entry ", l,
                     " is outside [0, depth=", depth, ")");
  MAGIST3R_REQUIRE(mlp_ratio > 0, "field mlp_ratio must be positive");
}

std::vector<int> VggtConfig::UsedLayers() const {
  std::set<int> used(dpt_intermediate_layer_idx.begin(), dpt_intermediate_layer_idx.end());
  used.insert(depth - 1);
  return {used.begin(), used.end()};
}

VggtConfig VggtConfig::FromJsonText(const std::string& text, const std::string& source) {
  nlohmann::json root;
  try {
    root = nlohmann::json::parse(text);
  } catch (const nlohmann::json::exception& e) {
    ThrowError(source, ": not valid JSON: ", e.what());
  }
  MAGIST3R_REQUIRE(root.is_object(), source, ": the VGGT config must be a JSON object");
  const nlohmann::json& j = root.contains("config") ? root["config"] : root;
  MAGIST3R_REQUIRE(j.is_object(), source, ": \"config\" must be a JSON object");
  VggtConfig c;
  static const std::set<std::string> kKeys = {
      "img_size", "patch_size", "num_register_tokens", "embed_dim", "depth", "num_heads",
      "patch_embed", "patch_embed_depth", "patch_embed_num_heads", "camera_trunk_depth",
      "camera_num_heads", "camera_iterations", "dpt_features", "dpt_out_channels",
      "dpt_intermediate_layer_idx", "rope_freq", "qk_norm", "enable_track", "mlp_ratio"};
  for (auto it = j.begin(); it != j.end(); ++it)
    MAGIST3R_REQUIRE(kKeys.count(it.key()), source, ": unknown VGGT config field '", it.key(), "'");
#define MAGIST3R_READ(field) \
  if (j.contains(#field)) Read(j, #field, source, &c.field)
  MAGIST3R_READ(img_size);
  MAGIST3R_READ(patch_size);
  MAGIST3R_READ(num_register_tokens);
  MAGIST3R_READ(embed_dim);
  MAGIST3R_READ(depth);
  MAGIST3R_READ(num_heads);
  MAGIST3R_READ(patch_embed);
  MAGIST3R_READ(patch_embed_depth);
  MAGIST3R_READ(patch_embed_num_heads);
  MAGIST3R_READ(camera_trunk_depth);
  MAGIST3R_READ(camera_num_heads);
  MAGIST3R_READ(camera_iterations);
  MAGIST3R_READ(dpt_features);
  MAGIST3R_READ(dpt_out_channels);
  MAGIST3R_READ(dpt_intermediate_layer_idx);
  MAGIST3R_READ(rope_freq);
  MAGIST3R_READ(qk_norm);
  MAGIST3R_READ(enable_track);
  MAGIST3R_READ(mlp_ratio);
#undef MAGIST3R_READ
  try {
    c.Check();
  } catch (const Error& e) {
    ThrowError(source, ": ", e.what());
  }
  return c;
}

VggtConfig VggtConfig::FromFile(const std::string& path) {
  RequireFile(path, "VGGT config file");  // a FIFO would block
  std::ifstream in(path);
  MAGIST3R_REQUIRE(in.good(), "VGGT config file not found or unreadable: ", path);
  std::stringstream ss;
  ss << in.rdbuf();
  return FromJsonText(ss.str(), path);
}

std::string VggtConfig::ToJson() const {
  nlohmann::json j = {{"img_size", img_size},
                      {"patch_size", patch_size},
                      {"num_register_tokens", num_register_tokens},
                      {"embed_dim", embed_dim},
                      {"depth", depth},
                      {"num_heads", num_heads},
                      {"patch_embed", patch_embed},
                      {"patch_embed_depth", patch_embed_depth},
                      {"patch_embed_num_heads", patch_embed_num_heads},
                      {"camera_trunk_depth", camera_trunk_depth},
                      {"camera_num_heads", camera_num_heads},
                      {"camera_iterations", camera_iterations},
                      {"dpt_features", dpt_features},
                      {"dpt_out_channels", dpt_out_channels},
                      {"dpt_intermediate_layer_idx", dpt_intermediate_layer_idx},
                      {"rope_freq", rope_freq},
                      {"qk_norm", qk_norm},
                      {"enable_track", enable_track},
                      {"mlp_ratio", mlp_ratio}};
  return j.dump();
}

}  // namespace magist3r
