#include "magist3r/nn/vggt/vggt_config.h"

#include <string>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "magist3r/util/check.h"

namespace magist3r {
namespace {

using ::testing::HasSubstr;

const std::string kVggtData = std::string(MAGIST3R_SOURCE_DIR) + "/data/vggt/";
const std::string kParity = kVggtData + "parity/";

std::string ErrorOf(const std::string& json) {
  try {
    VggtConfig::FromJsonText(json, "test.json");
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

TEST(VggtConfig, DefaultIsTheReleasedModel) {
  VggtConfig c;
  c.Check();
  EXPECT_EQ(c.embed_dim, 1024);
  EXPECT_EQ(c.depth, 24);
  EXPECT_EQ(c.UsedLayers(), (std::vector<int>{4, 11, 17, 23}));
  const VggtConfig released = VggtConfig::FromFile(kVggtData + "vggt_1b.json");
  EXPECT_EQ(released.ToJson(), c.ToJson());
}

TEST(VggtConfig, ReadsDevJsonAsIs) {
  const VggtConfig c = VggtConfig::FromFile(kParity + "dev.json");
  EXPECT_EQ(c.img_size, 56);
  EXPECT_EQ(c.embed_dim, 32);
  EXPECT_EQ(c.depth, 4);
  EXPECT_EQ(c.num_heads, 2);
  EXPECT_EQ(c.patch_embed_depth, 2);
  EXPECT_EQ(c.patch_embed_num_heads, 2);
  EXPECT_EQ(c.camera_trunk_depth, 2);
  EXPECT_EQ(c.camera_num_heads, 4);
  EXPECT_EQ(c.dpt_features, 16);
  EXPECT_EQ(c.dpt_out_channels, (std::vector<int>{8, 16, 32, 32}));
  EXPECT_EQ(c.dpt_intermediate_layer_idx, (std::vector<int>{0, 1, 2, 3}));
  EXPECT_EQ(c.UsedLayers(), (std::vector<int>{0, 1, 2, 3}));
  // Round trip.
  EXPECT_EQ(VggtConfig::FromJsonText(c.ToJson(), "x").ToJson(), c.ToJson());
}

TEST(VggtConfig, ErrorsNameTheField) {
  EXPECT_THAT(ErrorOf("{\"embed_dim\": 64, \"bogus\": 1}"), HasSubstr("unknown VGGT config field 'bogus'"));
  EXPECT_THAT(ErrorOf("{\"depth\": \"four\"}"), HasSubstr("'depth' has the wrong type"));
  EXPECT_THAT(ErrorOf("{\"num_heads\": 7}"), HasSubstr("field num_heads"));
  EXPECT_THAT(ErrorOf("{\"dpt_intermediate_layer_idx\": [1, 2, 3, 30]}"),
              HasSubstr("dpt_intermediate_layer_idx entry 30"));
  EXPECT_THAT(ErrorOf("{\"patch_embed\": \"conv\"}"), HasSubstr("field patch_embed"));
  EXPECT_THAT(ErrorOf("[1]"), HasSubstr("test.json"));
  // Integers are integers (not truncated), sizes are bounded before allocation.
  EXPECT_THAT(ErrorOf("{\"depth\": 4.5}"), HasSubstr("'depth' has the wrong type: must be an integer, got 4.5"));
  EXPECT_THAT(ErrorOf("{\"dpt_out_channels\": [16, 32.5, 64, 64]}"), HasSubstr("'dpt_out_channels' has the wrong type: must be an integer"));
  EXPECT_THAT(ErrorOf("{\"embed_dim\": 1000000000000}"), HasSubstr("'embed_dim' is out of range"));
  EXPECT_THAT(ErrorOf("{\"embed_dim\": 65536, \"num_heads\": 16}"), HasSubstr("field embed_dim must be at most 4096"));
  EXPECT_THAT(ErrorOf("{\"img_size\": 518000}"), HasSubstr("field img_size must be at most"));
  EXPECT_THAT(ErrorOf("{"), HasSubstr("not valid JSON"));
  try {
    VggtConfig::FromFile("/nonexistent/c.json");
    FAIL();
  } catch (const Error& e) {
    EXPECT_THAT(e.what(), HasSubstr("/nonexistent/c.json"));
  }
}

}  // namespace
}  // namespace magist3r
