#include "magist3r/nn/vggt_omega/vggt_omega_config.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <fstream>
#include <set>
#include <sstream>

#include <nlohmann/json.hpp>

#include "magist3r/io/file_utils.h"
#include "magist3r/util/check.h"

namespace magist3r {
namespace {

using Json = nlohmann::json;

// Reads the keys of one JSON object; `where` is "" or "patch_embed." etc.
class ObjectReader {
 public:
  ObjectReader(const Json& j, std::string source, std::string where)
      : j_(j), source_(std::move(source)), where_(std::move(where)) {
    MAGIST3R_REQUIRE(j_.is_object(), source_, ": config field '", Trimmed(), "' must be a JSON object, got ",
                     j_.dump());
  }

  void Int(const char* key, int* out) {
    if (!Take(key)) return;
    *out = ToInt(j_.at(key), key);
  }
  void Double(const char* key, double* out) {
    if (!Take(key)) return;
    const Json& v = j_.at(key);
    MAGIST3R_REQUIRE(v.is_number() && std::isfinite(v.get<double>()), source_, ": config field '", where_, key,
                     "' must be a number, got ", v.dump());
    *out = v.get<double>();
  }
  void OptionalDouble(const char* key, std::optional<double>* out) {
    if (!Take(key)) return;
    if (j_.at(key).is_null()) {
      out->reset();
      return;
    }
    double v = 0;
    Double(key, &v);
    *out = v;
  }
  void Bool(const char* key, bool* out) {
    if (!Take(key)) return;
    const Json& v = j_.at(key);
    MAGIST3R_REQUIRE(v.is_boolean(), source_, ": config field '", where_, key, "' must be true or false, got ",
                     v.dump());
    *out = v.get<bool>();
  }
  void String(const char* key, std::string* out) {
    if (!Take(key)) return;
    const Json& v = j_.at(key);
    MAGIST3R_REQUIRE(v.is_string(), source_, ": config field '", where_, key, "' must be a string, got ",
                     v.dump());
    *out = v.get<std::string>();
  }
  void IntList(const char* key, std::vector<int>* out) {
    if (!Take(key)) return;
    const Json& v = j_.at(key);
    MAGIST3R_REQUIRE(v.is_array() && v.size() <= 256, source_, ": config field '", where_, key,
                     "' must be a list of integers, got ", v.dump());
    out->clear();
    for (const auto& e : v) out->push_back(ToInt(e, key));
  }
  // A key that must equal a value fixed elsewhere (e.g. dense_head.dim_in = 2 * embed_dim).
  void MustEqual(const char* key, int expected, const char* why) {
    if (!Take(key)) return;
    const int v = ToInt(j_.at(key), key);
    MAGIST3R_REQUIRE(v == expected, source_, ": config field '", where_, key, "' is ", v, " but must be ",
                     expected, " (", why, ")");
  }
  bool Has(const char* key) const { return j_.contains(key); }
  const Json& At(const char* key) {
    Take(key);
    return j_.at(key);
  }
  // Every key must have been read.
  void Finish() const {
    for (auto it = j_.begin(); it != j_.end(); ++it)
      MAGIST3R_REQUIRE(seen_.count(it.key()), source_, ": unknown VGGT-Omega config field '", where_, it.key(),
                       "'");
  }

 private:
  std::string Trimmed() const { return where_.empty() ? "" : where_.substr(0, where_.size() - 1); }
  bool Take(const char* key) {
    seen_.insert(key);
    return j_.contains(key);
  }
  int ToInt(const Json& v, const char* key) const {
    constexpr long long kMax = 1 << 20;
    MAGIST3R_REQUIRE(v.is_number_integer(), source_, ": config field '", where_, key,
                     "' must be an integer, got ", v.dump());
    const long long x = v.is_number_unsigned()
                            ? static_cast<long long>(std::min<std::uint64_t>(v.get<std::uint64_t>(), kMax + 1))
                            : v.get<long long>();
    MAGIST3R_REQUIRE(x >= -kMax && x <= kMax, source_, ": config field '", where_, key, "' is out of range, got ",
                     v.dump());
    return static_cast<int>(x);
  }

  const Json& j_;
  std::string source_, where_;
  std::set<std::string> seen_;
};

bool Contains(const std::vector<int>& v, int x) { return std::find(v.begin(), v.end(), x) != v.end(); }

Json OptionalJson(const std::optional<double>& v) { return v ? Json(*v) : Json(nullptr); }

}  // namespace

void VggtOmegaConfig::Check() const {
  const auto& pe = patch_embed;
  const std::pair<const char*, std::pair<int, int>> kBounded[] = {
      {"patch_size", {patch_size, 128}},
      {"embed_dim", {embed_dim, 8192}},
      {"depth", {depth, 256}},
      {"num_heads", {num_heads, 256}},
      {"num_register_tokens", {num_register_tokens, 1024}},
      {"patch_embed.depth", {pe.depth, 256}},
      {"patch_embed.num_heads", {pe.num_heads, 256}},
      {"patch_embed.n_storage_tokens", {pe.n_storage_tokens, 1024}},
      {"patch_embed.img_size", {pe.img_size, 1 << 16}},
      {"dense_head.features", {dense_head.features, 8192}}};
  for (const auto& [name, vm] : kBounded)
    MAGIST3R_REQUIRE(vm.first <= vm.second, "field ", name, " must be at most ", vm.second, ", got ", vm.first);
  MAGIST3R_REQUIRE(patch_size > 0 && patch_size % 4 == 0,
                   "field patch_size must be a positive multiple of 4 (the dense head decodes from 1/4 scale), got ",
                   patch_size);
  MAGIST3R_REQUIRE(embed_dim > 0, "field embed_dim must be positive, got ", embed_dim);
  MAGIST3R_REQUIRE(depth > 0, "field depth must be positive, got ", depth);
  MAGIST3R_REQUIRE(num_heads > 0 && embed_dim % (4 * num_heads) == 0,
                   "field num_heads: embed_dim (", embed_dim, ") must be a multiple of 4 * num_heads (RoPE), got ",
                   num_heads);
  MAGIST3R_REQUIRE(std::isfinite(mlp_ratio) && mlp_ratio > 0 && mlp_ratio <= 64,
                   "field mlp_ratio must be in (0, 64], got ", mlp_ratio);
  MAGIST3R_REQUIRE(num_register_tokens >= 0, "field num_register_tokens must be >= 0, got ", num_register_tokens);
  for (int i : register_attention_block_indices)
    MAGIST3R_REQUIRE(i >= 0 && i < depth, "field register_attention_block_indices contains invalid block index ", i,
                     " (depth ", depth, ")");
  for (int i : cached_layer_indices)
    MAGIST3R_REQUIRE(i >= 0 && i < depth, "field cached_layer_indices contains invalid block index ", i, " (depth ",
                     depth, ")");
  MAGIST3R_REQUIRE(Contains(cached_layer_indices, depth - 1),
                   "field cached_layer_indices must contain the last block (", depth - 1,
                   "): the camera and dense heads and the outputs read it");
  // Patch embed.
  MAGIST3R_REQUIRE(pe.in_chans == 3, "field patch_embed.in_chans must be 3, got ", pe.in_chans);
  MAGIST3R_REQUIRE(pe.img_size > 0, "field patch_embed.img_size must be positive");
  MAGIST3R_REQUIRE(pe.depth >= 0, "field patch_embed.depth must be >= 0, got ", pe.depth);
  MAGIST3R_REQUIRE(pe.num_heads > 0 && embed_dim % (4 * pe.num_heads) == 0, "field patch_embed.num_heads: embed_dim (",
                   embed_dim, ") must be a multiple of 4 * num_heads (RoPE), got ", pe.num_heads);
  MAGIST3R_REQUIRE(std::isfinite(pe.ffn_ratio) && pe.ffn_ratio > 0 && pe.ffn_ratio <= 64,
                   "field patch_embed.ffn_ratio must be in (0, 64], got ", pe.ffn_ratio);
  const bool both_periods = pe.pos_embed_rope_min_period && pe.pos_embed_rope_max_period;
  MAGIST3R_REQUIRE(pe.pos_embed_rope_base.has_value() != both_periods,
                   "fields patch_embed.pos_embed_rope_base / _min_period + _max_period: give either the base or "
                   "both periods");
  MAGIST3R_REQUIRE(!pe.pos_embed_rope_base || *pe.pos_embed_rope_base > 0,
                   "field patch_embed.pos_embed_rope_base must be positive");
  MAGIST3R_REQUIRE(!both_periods || (*pe.pos_embed_rope_min_period > 0 && *pe.pos_embed_rope_max_period > 0),
                   "fields patch_embed.pos_embed_rope_min_period/max_period must be positive");
  const std::set<std::string> kCoords = {"min", "max", "separate"};
  MAGIST3R_REQUIRE(kCoords.count(pe.pos_embed_rope_normalize_coords),
                   "field patch_embed.pos_embed_rope_normalize_coords must be \"min\", \"max\" or \"separate\", got \"",
                   pe.pos_embed_rope_normalize_coords, "\"");
  MAGIST3R_REQUIRE(pe.pos_embed_rope_dtype == "fp32", "field patch_embed.pos_embed_rope_dtype: only \"fp32\" is "
                   "ported (the released model's), got \"", pe.pos_embed_rope_dtype, "\"");
  const std::set<std::string> kNorms = {"layernorm", "layernormbf16", "rmsnorm"};
  MAGIST3R_REQUIRE(kNorms.count(pe.norm_layer),
                   "field patch_embed.norm_layer must be \"layernorm\", \"layernormbf16\" or \"rmsnorm\", got \"",
                   pe.norm_layer, "\"");
  MAGIST3R_REQUIRE(pe.ffn_layer == "mlp", "field patch_embed.ffn_layer: only \"mlp\" is ported (the released "
                   "model's), got \"", pe.ffn_layer, "\"");
  MAGIST3R_REQUIRE(pe.n_storage_tokens >= 0, "field patch_embed.n_storage_tokens must be >= 0");
  // Heads: the camera head's trunk has 16 heads (fixed by the reference).
  MAGIST3R_REQUIRE(!enable_camera || (2 * embed_dim) % 16 == 0,
                   "field embed_dim: the camera head needs 2 * embed_dim to be a multiple of its 16 heads, got ",
                   embed_dim);
  const auto& dh = dense_head;
  if (enable_depth) {
    MAGIST3R_REQUIRE(dh.features > 0, "field dense_head.features must be positive, got ", dh.features);
    MAGIST3R_REQUIRE(dh.out_channels.size() == 4, "field dense_head.out_channels needs 4 entries, got ",
                     dh.out_channels.size());
    for (int c : dh.out_channels)
      MAGIST3R_REQUIRE(c > 0 && c <= 8192, "field dense_head.out_channels entries must be in [1, 8192], got ", c);
    MAGIST3R_REQUIRE(dh.intermediate_layer_idx.size() == 4, "field dense_head.intermediate_layer_idx needs 4 "
                     "entries, got ", dh.intermediate_layer_idx.size());
    for (int l : dh.intermediate_layer_idx)
      MAGIST3R_REQUIRE(Contains(cached_layer_indices, l), "field dense_head.intermediate_layer_idx: layer ", l,
                       " is not in cached_layer_indices (the aggregator would not keep it)");
  }
}

VggtOmegaConfig VggtOmegaConfig::FromJsonText(const std::string& text, const std::string& source) {
  Json root;
  try {
    root = Json::parse(text);
  } catch (const Json::exception& e) {
    ThrowError(source, ": not valid JSON: ", e.what());
  }
  MAGIST3R_REQUIRE(root.is_object(), source, ": the VGGT-Omega config must be a JSON object");
  const Json& j = root.contains("config") ? root["config"] : root;
  VggtOmegaConfig c;
  ObjectReader r(j, source, "");
  r.Int("patch_size", &c.patch_size);
  r.Int("embed_dim", &c.embed_dim);
  r.Bool("enable_camera", &c.enable_camera);
  r.Bool("enable_depth", &c.enable_depth);
  bool alignment = false;
  r.Bool("enable_alignment", &alignment);
  MAGIST3R_REQUIRE(!alignment, source, ": config field 'enable_alignment': the text-alignment head is not ported "
                   "(the released model has none)");
  r.Int("depth", &c.depth);
  r.Int("num_heads", &c.num_heads);
  r.Double("mlp_ratio", &c.mlp_ratio);
  r.Int("num_register_tokens", &c.num_register_tokens);
  r.IntList("register_attention_block_indices", &c.register_attention_block_indices);
  r.IntList("cached_layer_indices", &c.cached_layer_indices);
  if (r.Has("patch_embed")) {
    ObjectReader p(r.At("patch_embed"), source, "patch_embed.");
    auto& pe = c.patch_embed;
    p.Int("img_size", &pe.img_size);
    p.MustEqual("patch_size", c.patch_size, "the aggregator passes its patch_size");
    p.MustEqual("embed_dim", c.embed_dim, "the aggregator passes its embed_dim");
    p.Int("in_chans", &pe.in_chans);
    p.OptionalDouble("pos_embed_rope_base", &pe.pos_embed_rope_base);
    p.OptionalDouble("pos_embed_rope_min_period", &pe.pos_embed_rope_min_period);
    p.OptionalDouble("pos_embed_rope_max_period", &pe.pos_embed_rope_max_period);
    p.String("pos_embed_rope_normalize_coords", &pe.pos_embed_rope_normalize_coords);
    p.OptionalDouble("pos_embed_rope_shift_coords", &pe.pos_embed_rope_shift_coords);
    p.OptionalDouble("pos_embed_rope_jitter_coords", &pe.pos_embed_rope_jitter_coords);
    p.OptionalDouble("pos_embed_rope_rescale_coords", &pe.pos_embed_rope_rescale_coords);
    p.String("pos_embed_rope_dtype", &pe.pos_embed_rope_dtype);
    p.Int("depth", &pe.depth);
    p.Int("num_heads", &pe.num_heads);
    p.Double("ffn_ratio", &pe.ffn_ratio);
    p.Bool("qkv_bias", &pe.qkv_bias);
    p.Double("drop_path_rate", &pe.drop_path_rate);
    p.OptionalDouble("layerscale_init", &pe.layerscale_init);
    p.String("norm_layer", &pe.norm_layer);
    p.String("ffn_layer", &pe.ffn_layer);
    p.Bool("ffn_bias", &pe.ffn_bias);
    p.Bool("proj_bias", &pe.proj_bias);
    p.Int("n_storage_tokens", &pe.n_storage_tokens);
    p.Bool("mask_k_bias", &pe.mask_k_bias);
    p.Bool("untie_cls_and_patch_norms", &pe.untie_cls_and_patch_norms);
    p.Bool("untie_global_and_local_cls_norm", &pe.untie_global_and_local_cls_norm);
    p.Finish();
  }
  if (r.Has("camera_head")) {
    ObjectReader p(r.At("camera_head"), source, "camera_head.");
    p.MustEqual("dim_in", 2 * c.embed_dim, "VGGTOmega passes 2 * embed_dim");
    p.Finish();
  }
  if (r.Has("dense_head")) {
    ObjectReader p(r.At("dense_head"), source, "dense_head.");
    p.MustEqual("dim_in", 2 * c.embed_dim, "VGGTOmega passes 2 * embed_dim");
    p.MustEqual("patch_size", c.patch_size, "VGGTOmega passes its patch_size");
    p.Int("features", &c.dense_head.features);
    p.IntList("out_channels", &c.dense_head.out_channels);
    p.IntList("intermediate_layer_idx", &c.dense_head.intermediate_layer_idx);
    p.Finish();
  }
  r.Finish();
  try {
    c.Check();
  } catch (const Error& e) {
    ThrowError(source, ": ", e.what());
  }
  return c;
}

VggtOmegaConfig VggtOmegaConfig::FromFile(const std::string& path) {
  RequireFile(path, "VGGT-Omega config file");
  std::ifstream in(path);
  MAGIST3R_REQUIRE(in.good(), "VGGT-Omega config file not found or unreadable: ", path);
  std::stringstream ss;
  ss << in.rdbuf();
  return FromJsonText(ss.str(), path);
}

std::string VggtOmegaConfig::ToJson() const {
  const auto& pe = patch_embed;
  Json p = {{"img_size", pe.img_size},
            {"in_chans", pe.in_chans},
            {"pos_embed_rope_base", OptionalJson(pe.pos_embed_rope_base)},
            {"pos_embed_rope_min_period", OptionalJson(pe.pos_embed_rope_min_period)},
            {"pos_embed_rope_max_period", OptionalJson(pe.pos_embed_rope_max_period)},
            {"pos_embed_rope_normalize_coords", pe.pos_embed_rope_normalize_coords},
            {"pos_embed_rope_shift_coords", OptionalJson(pe.pos_embed_rope_shift_coords)},
            {"pos_embed_rope_jitter_coords", OptionalJson(pe.pos_embed_rope_jitter_coords)},
            {"pos_embed_rope_rescale_coords", OptionalJson(pe.pos_embed_rope_rescale_coords)},
            {"pos_embed_rope_dtype", pe.pos_embed_rope_dtype},
            {"depth", pe.depth},
            {"num_heads", pe.num_heads},
            {"ffn_ratio", pe.ffn_ratio},
            {"qkv_bias", pe.qkv_bias},
            {"drop_path_rate", pe.drop_path_rate},
            {"layerscale_init", OptionalJson(pe.layerscale_init)},
            {"norm_layer", pe.norm_layer},
            {"ffn_layer", pe.ffn_layer},
            {"ffn_bias", pe.ffn_bias},
            {"proj_bias", pe.proj_bias},
            {"n_storage_tokens", pe.n_storage_tokens},
            {"mask_k_bias", pe.mask_k_bias},
            {"untie_cls_and_patch_norms", pe.untie_cls_and_patch_norms},
            {"untie_global_and_local_cls_norm", pe.untie_global_and_local_cls_norm}};
  Json j = {{"patch_size", patch_size},
            {"embed_dim", embed_dim},
            {"enable_camera", enable_camera},
            {"enable_depth", enable_depth},
            {"depth", depth},
            {"num_heads", num_heads},
            {"mlp_ratio", mlp_ratio},
            {"num_register_tokens", num_register_tokens},
            {"register_attention_block_indices", register_attention_block_indices},
            {"cached_layer_indices", cached_layer_indices},
            {"patch_embed", p},
            {"camera_head", Json::object()},
            {"dense_head",
             {{"features", dense_head.features},
              {"out_channels", dense_head.out_channels},
              {"intermediate_layer_idx", dense_head.intermediate_layer_idx}}}};
  return j.dump();
}

}  // namespace magist3r
