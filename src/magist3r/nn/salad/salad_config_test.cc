// The SALAD configuration and the errors a user sees for wrong weights.
#include <cstdio>
#include <filesystem>
#include <functional>
#include <fstream>
#include <string>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "magist3r/io/safetensors.h"
#include "magist3r/nn/salad/salad_config.h"
#include "magist3r/nn/salad/salad_runner.h"
#include "magist3r/util/check.h"

namespace magist3r {
namespace {

using ::testing::AllOf;
using ::testing::HasSubstr;

const std::string kParity = std::string(MAGIST3R_SOURCE_DIR) + "/data/salad/parity/";

std::string ErrorOf(const std::function<void()>& f) {
  try {
    f();
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

std::string TempPath(const std::string& name) {
  return (std::filesystem::temp_directory_path() / ("salad_config_test_" + name)).string();
}

TEST(SaladConfig, DefaultsAreDinoV2VitB14At322) {
  const SaladConfig c;
  EXPECT_EQ(c.embed_dim, 768);
  EXPECT_EQ(c.depth, 12);
  EXPECT_EQ(c.num_heads, 12);
  EXPECT_EQ(c.patch_size, 14);
  EXPECT_EQ(c.img_size, 518);
  EXPECT_EQ(c.resolution, 322);
  const SaladConfig dev = SaladConfig::FromFile(kParity + "dev.json");
  EXPECT_EQ(dev.embed_dim, 32);
  EXPECT_EQ(dev.depth, 3);
  const SaladConfig round = SaladConfig::FromJsonText(dev.ToJson(), "round trip");
  EXPECT_EQ(round.ToJson(), dev.ToJson());
}

TEST(SaladConfig, BadFieldsAreNamed) {
  EXPECT_THAT(ErrorOf([] { SaladConfig::FromJsonText(R"({"embed_dims": 768})", "c.json"); }),
              AllOf(HasSubstr("c.json"), HasSubstr("unknown SALAD config field 'embed_dims'")));
  EXPECT_THAT(ErrorOf([] { SaladConfig::FromJsonText(R"({"depth": 2.5})", "c.json"); }),
              AllOf(HasSubstr("c.json"), HasSubstr("'depth'"), HasSubstr("integer")));
  EXPECT_THAT(ErrorOf([] { SaladConfig::FromJsonText(R"({"resolution": 320})", "c.json"); }),
              AllOf(HasSubstr("resolution (320)"), HasSubstr("multiple of patch_size (14)")));
  EXPECT_THAT(ErrorOf([] { SaladConfig::FromJsonText(R"({"num_heads": 5})", "c.json"); }),
              HasSubstr("multiple of num_heads"));
  EXPECT_THAT(ErrorOf([] { SaladConfig::FromJsonText("[1]", "c.json"); }), HasSubstr("JSON object"));
  EXPECT_THAT(ErrorOf([] { SaladConfig::FromFile("/nonexistent/c.json"); }), HasSubstr("/nonexistent/c.json"));
}

TEST(SaladWeights, AMissingFileSaysWhereToGetTheCheckpoint) {
  SaladRunnerOptions o;
  EXPECT_THAT(ErrorOf([&] { SaladRunner::Create(o); }),
              AllOf(HasSubstr("--weights"), HasSubstr("convert_salad_checkpoint.py")));
  o.weights = "/nonexistent/salad.safetensors";
  EXPECT_THAT(ErrorOf([&] { SaladRunner::Create(o); }),
              AllOf(HasSubstr("/nonexistent/salad.safetensors"), HasSubstr("dino_salad")));
}

// A copy of the dev weights with one tensor dropped or reshaped.
std::string WriteDamagedWeights(const std::string& name, const std::string& drop, const std::string& reshape) {
  auto in = SafetensorsFile::Open(kParity + "dev.safetensors");
  SafetensorsWriter w;
  for (const auto& [tensor, view] : in->tensors()) {
    if (tensor.rfind("w.", 0) != 0 || tensor == drop) continue;
    std::vector<float> data = view.ToFloat();
    std::vector<std::int64_t> shape = view.shape;
    if (tensor == reshape) {
      shape = {static_cast<std::int64_t>(data.size())};
    }
    w.AddF32(tensor, shape, data);
  }
  const std::string path = TempPath(name);
  w.Write(path);
  return path;
}

TEST(SaladWeights, AWrongOrPartialCheckpointNamesTheTensors) {
  SaladRunnerOptions o;
  o.config = kParity + "dev.json";
  o.weights = WriteDamagedWeights("missing.safetensors", "w.backbone.model.blocks.1.attn.qkv.weight", "");
  EXPECT_THAT(ErrorOf([&] { SaladRunner::Create(o); }),
              AllOf(HasSubstr("SALAD weights"), HasSubstr("missing (1)"),
                    HasSubstr("backbone.model.blocks.1.attn.qkv.weight")));
  o.weights = WriteDamagedWeights("shape.safetensors", "", "w.backbone.model.blocks.0.mlp.fc1.weight");
  EXPECT_THAT(ErrorOf([&] { SaladRunner::Create(o); }),
              AllOf(HasSubstr("wrong shape (1)"), HasSubstr("backbone.model.blocks.0.mlp.fc1.weight")));
  o.weights = WriteDamagedWeights("agg.safetensors", "w.aggregator.score.3.weight", "");
  EXPECT_THAT(ErrorOf([&] { SaladRunner::Create(o); }), HasSubstr("lack tensor 'w.aggregator.score.3.weight'"));
  // The dev weights with the released backbone configuration: the widths disagree.
  o.weights = kParity + "dev.safetensors";
  o.config = "";
  EXPECT_THAT(ErrorOf([&] { SaladRunner::Create(o); }),
              AllOf(HasSubstr("32-wide tokens"), HasSubstr("embed_dim 768")));
  // Not SALAD at all.
  o.weights = std::string(MAGIST3R_SOURCE_DIR) + "/data/vggt/parity/dev.safetensors";
  EXPECT_THAT(ErrorOf([&] { SaladRunner::Create(o); }),
              AllOf(HasSubstr("does not look like SALAD weights"), HasSubstr("convert_salad_checkpoint.py")));
}

}  // namespace
}  // namespace magist3r
