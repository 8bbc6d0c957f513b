// The port against the reference Python outputs in data/vggt/parity/dev.safetensors:
// every output to 1e-4 relative error (max abs error / max abs value).
#include <cstdio>
#include <string>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <torch/torch.h>

#include "magist3r/io/safetensors.h"
#include "magist3r/nn/parity_testing.h"
#include "magist3r/nn/vggt/vggt_model.h"
#include "magist3r/nn/vggt/weights.h"
#include "magist3r/util/check.h"
#include "magist3r/util/timer.h"

namespace magist3r::vggt {
namespace {

using nn_testing::RelativeError;
using nn_testing::ToTensor;

using ::testing::HasSubstr;

// The parity vectors made by scripts/make_vggt_vectors.py (data/vggt/README.md).
const std::string kParity = std::string(MAGIST3R_SOURCE_DIR) + "/data/vggt/parity/";
constexpr double kTolerance = 1e-4;

class VggtParity : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    file_ = SafetensorsFile::Open(kParity + "dev.safetensors").release();
    model_ = new VggtModel(VggtConfig::FromFile(kParity + "dev.json"), torch::TensorOptions());
    LoadWeights(**model_, *file_, DetectWeightPrefix(*file_));
    (*model_)->eval();
  }
  static void TearDownTestSuite() {
    delete model_;
    delete file_;
  }

  void CheckCase(const std::string& name) {
    const std::string in = "in." + name + ".images";
    torch::Tensor images = ToTensor(file_->Get(in));
    ForwardOptions options;
    options.keep_all_layers = true;
    options.frames_chunk_size = 2;  // exercise the frame chunking of the DPT heads
    options.attention_chunk_bytes = 1 << 20;  // and the query chunking of attention
    Timer timer;
    VggtOutput out = (*model_)->forward(images, options);
    const double seconds = timer.Seconds();
    const std::string p = "out." + name + ".";
    auto check = [&](const std::string& key, const torch::Tensor& got) {
      const torch::Tensor want = ToTensor(file_->Get(p + key));
      ASSERT_EQ(got.sizes().vec(), want.sizes().vec()) << key;
      const double err = RelativeError(got, want);
      std::printf("  %s %-20s max rel err %.3g\n", name.c_str(), key.c_str(), err);
      EXPECT_LT(err, kTolerance) << name << " " << key;
    };
    for (int i = 0; i < 4; ++i) check("pose_enc_iter" + std::to_string(i), out.pose_enc_list.at(i));
    check("pose_enc", out.pose_enc);
    for (const auto& [k, layer] : out.layers) check("aggregator_layer" + std::to_string(k), layer);
    EXPECT_EQ(out.layers.size(), 4u);
    check("depth", out.depth);
    check("depth_conf", out.depth_conf);
    check("world_points", out.world_points);
    check("world_points_conf", out.world_points_conf);
    check("extrinsic", out.extrinsic);
    check("intrinsic", out.intrinsic);
    check("points_from_depth", UnprojectDepth(out.depth, out.extrinsic, out.intrinsic));
    std::printf("  %s: forward %.2f s\n", name.c_str(), seconds);
  }

  static SafetensorsFile* file_;
  static VggtModel* model_;
};
SafetensorsFile* VggtParity::file_ = nullptr;
VggtModel* VggtParity::model_ = nullptr;

TEST_F(VggtParity, Case0) { CheckCase("case0"); }
TEST_F(VggtParity, Case1) { CheckCase("case1"); }

TEST_F(VggtParity, DefaultOptionsKeepOnlyTheUsedLayersAndAgree) {
  torch::Tensor images = ToTensor(file_->Get("in.case0.images"));
  VggtOutput out = (*model_)->forward(images, ForwardOptions{});
  EXPECT_EQ(out.layers.size(), 4u);  // dev config: the heads read all 4
  EXPECT_LT(RelativeError(out.depth, ToTensor(file_->Get("out.case0.depth"))), kTolerance);
}

TEST(VggtWeights, MismatchesAreListed) {
  auto file = SafetensorsFile::Open(kParity + "dev.safetensors");
  // Dev weights with the released configuration.
  VggtModel big(VggtConfig{}, torch::TensorOptions().device(torch::kMeta));
  try {
    LoadWeights(*big, *file, "w.");
    FAIL() << "expected an error";
  } catch (const Error& e) {
    const std::string msg = e.what();
    EXPECT_THAT(msg, HasSubstr("do not match the model configuration"));
    EXPECT_THAT(msg, HasSubstr("missing ("));
    EXPECT_THAT(msg, HasSubstr("wrong shape ("));
    EXPECT_THAT(msg, HasSubstr("aggregator.camera_token: file [1, 2, 1, 32], model [1, 2, 1, 1024]"));
    EXPECT_THAT(msg, HasSubstr("aggregator.patch_embed.blocks.2.attn.qkv.weight [3072, 1024]"));
    EXPECT_THAT(msg, HasSubstr("more"));
  }
  // A config with fewer blocks than the weights: the extra tensors are listed.
  VggtConfig small = VggtConfig::FromFile(kParity + "dev.json");
  small.depth = 3;
  small.dpt_intermediate_layer_idx = {0, 1, 2, 2};
  VggtModel model(small, torch::TensorOptions());
  try {
    LoadWeights(*model, *file, "w.");
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_THAT(e.what(), HasSubstr("unexpected ("));
    EXPECT_THAT(e.what(), HasSubstr("aggregator.global_blocks.3.norm1.weight"));
  }
  EXPECT_EQ(DetectWeightPrefix(*file), "w.");
  const std::string other = ::testing::TempDir() + "/not_vggt.safetensors";
  SafetensorsWriter writer;
  writer.AddF32("something.else", {1}, std::vector<float>{1});
  writer.Write(other);
  try {
    DetectWeightPrefix(*SafetensorsFile::Open(other));
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_THAT(e.what(), HasSubstr("does not look like VGGT weights"));
    EXPECT_THAT(e.what(), HasSubstr("convert_vggt_checkpoint.py"));
  }
}

}  // namespace
}  // namespace magist3r::vggt
