#include "magist3r/nn/vggt_omega/vggt_omega_config.h"

#include <string>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "magist3r/util/check.h"

namespace magist3r {
namespace {

using ::testing::HasSubstr;

const std::string kData = std::string(MAGIST3R_SOURCE_DIR) + "/data/vggt_omega/";

std::string ErrorOf(const std::string& json) {
  try {
    VggtOmegaConfig::FromJsonText(json, "test.json");
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

TEST(VggtOmegaConfig, DefaultIsTheReleasedModel) {
  VggtOmegaConfig c;
  c.Check();
  EXPECT_EQ(c.patch_size, 16);
  EXPECT_EQ(c.embed_dim, 1024);
  EXPECT_EQ(c.depth, 24);
  EXPECT_EQ(c.num_heads, 16);
  EXPECT_EQ(c.num_register_tokens, 16);
  EXPECT_EQ(c.patch_token_start(), 17);
  EXPECT_EQ(c.register_attention_block_indices, (std::vector<int>{2, 6, 9, 14, 20}));
  EXPECT_EQ(c.cached_layer_indices, (std::vector<int>{4, 11, 17, 23}));
  EXPECT_EQ(c.patch_embed.depth, 24);
  EXPECT_EQ(c.patch_embed.n_storage_tokens, 4);
  EXPECT_EQ(c.patch_embed.norm_layer, "layernormbf16");
  EXPECT_EQ(c.dense_head.intermediate_layer_idx, (std::vector<int>{4, 11, 17, 23}));
  // Absent keys mean the released model; the written-out released file is the same.
  EXPECT_EQ(VggtOmegaConfig::FromJsonText("{}", "empty").ToJson(), c.ToJson());
  EXPECT_EQ(VggtOmegaConfig::FromFile(kData + "vggt_omega_1b.json").ToJson(), c.ToJson());
  // ToJson reads back to itself.
  EXPECT_EQ(VggtOmegaConfig::FromJsonText(c.ToJson(), "round trip").ToJson(), c.ToJson());
}

TEST(VggtOmegaConfig, ReadsTheDevConfig) {
  const VggtOmegaConfig c = VggtOmegaConfig::FromFile(kData + "parity/dev.json");
  EXPECT_EQ(c.embed_dim, 32);
  EXPECT_EQ(c.depth, 5);
  EXPECT_EQ(c.num_heads, 2);
  EXPECT_EQ(c.num_register_tokens, 5);
  EXPECT_EQ(c.register_attention_block_indices, (std::vector<int>{1, 3}));
  EXPECT_EQ(c.cached_layer_indices, (std::vector<int>{0, 2, 3, 4}));
  EXPECT_EQ(c.patch_embed.depth, 2);
  EXPECT_EQ(c.patch_embed.num_heads, 2);
  EXPECT_EQ(c.dense_head.features, 16);
  EXPECT_EQ(c.dense_head.out_channels, (std::vector<int>{8, 16, 32, 32}));
  EXPECT_EQ(c.dense_head.intermediate_layer_idx, (std::vector<int>{0, 2, 3, 4}));
  EXPECT_EQ(VggtOmegaConfig::FromJsonText(c.ToJson(), "round trip").ToJson(), c.ToJson());
}

TEST(VggtOmegaConfig, UnknownKeysAreErrorsNamingTheKey) {
  EXPECT_THAT(ErrorOf(R"({"dept": 3})"), HasSubstr("unknown VGGT-Omega config field 'dept'"));
  EXPECT_THAT(ErrorOf(R"({"patch_embed": {"depht": 2}})"),
              HasSubstr("unknown VGGT-Omega config field 'patch_embed.depht'"));
  EXPECT_THAT(ErrorOf(R"({"dense_head": {"feature": 2}})"),
              HasSubstr("unknown VGGT-Omega config field 'dense_head.feature'"));
  EXPECT_THAT(ErrorOf(R"({"camera_head": {"num_heads": 8}})"),
              HasSubstr("unknown VGGT-Omega config field 'camera_head.num_heads'"));
  EXPECT_THAT(ErrorOf(R"({"config": {"embed_dim": 64, "x": 1}})"), HasSubstr("'x'"));
}

TEST(VggtOmegaConfig, BadValuesAreErrorsNamingTheField) {
  EXPECT_THAT(ErrorOf(R"({"depth": 4.5})"), HasSubstr("'depth' must be an integer"));
  EXPECT_THAT(ErrorOf(R"({"depth": 10})"),
              HasSubstr("register_attention_block_indices contains invalid block index 14 (depth 10)"));
  EXPECT_THAT(ErrorOf(R"({"depth": 10, "register_attention_block_indices": []})"),
              HasSubstr("cached_layer_indices contains invalid block index 11"));
  EXPECT_THAT(ErrorOf(R"({"register_attention_block_indices": [24]})"),
              HasSubstr("register_attention_block_indices contains invalid block index 24"));
  EXPECT_THAT(ErrorOf(R"({"cached_layer_indices": [4, 11, 17]})"), HasSubstr("must contain the last block (23)"));
  EXPECT_THAT(ErrorOf(R"({"cached_layer_indices": [3, 11, 17, 23]})"),
              HasSubstr("dense_head.intermediate_layer_idx: layer 4 is not in cached_layer_indices"));
  EXPECT_THAT(ErrorOf(R"({"num_heads": 12})"), HasSubstr("field num_heads"));
  EXPECT_THAT(ErrorOf(R"({"patch_size": 14})"), HasSubstr("field patch_size must be a positive multiple of 4"));
  EXPECT_THAT(ErrorOf(R"({"dense_head": {"dim_in": 1024}})"), HasSubstr("'dense_head.dim_in' is 1024 but must be 2048"));
  EXPECT_THAT(ErrorOf(R"({"patch_embed": {"embed_dim": 768}})"), HasSubstr("'patch_embed.embed_dim' is 768"));
  EXPECT_THAT(ErrorOf(R"({"patch_embed": {"ffn_layer": "swiglu"}})"), HasSubstr("patch_embed.ffn_layer"));
  EXPECT_THAT(ErrorOf(R"({"patch_embed": {"norm_layer": "batchnorm"}})"), HasSubstr("patch_embed.norm_layer"));
  EXPECT_THAT(ErrorOf(R"({"patch_embed": {"pos_embed_rope_dtype": "bf16"}})"),
              HasSubstr("patch_embed.pos_embed_rope_dtype"));
  EXPECT_THAT(ErrorOf(R"({"enable_alignment": true})"), HasSubstr("text-alignment head is not ported"));
  EXPECT_THAT(ErrorOf(R"({"patch_embed": 3})"), HasSubstr("'patch_embed' must be a JSON object"));
  EXPECT_THAT(ErrorOf("[1]"), HasSubstr("must be a JSON object"));
  EXPECT_THAT(ErrorOf("{"), HasSubstr("not valid JSON"));
  EXPECT_THAT(ErrorOf(R"({"embed_dim": 100000000})"), HasSubstr("out of range"));
  // Valid non-default values are read.
  const VggtOmegaConfig c = VggtOmegaConfig::FromJsonText(
      R"({"depth": 2, "register_attention_block_indices": [1], "cached_layer_indices": [0, 1],
          "patch_embed": {"depth": 2, "layerscale_init": null, "norm_layer": "rmsnorm"},
          "dense_head": {"intermediate_layer_idx": [0, 1, 1, 1]}})",
      "test.json");
  EXPECT_EQ(c.depth, 2);
  EXPECT_FALSE(c.patch_embed.layerscale_init.has_value());
  EXPECT_EQ(c.patch_embed.norm_layer, "rmsnorm");
}

}  // namespace
}  // namespace magist3r
