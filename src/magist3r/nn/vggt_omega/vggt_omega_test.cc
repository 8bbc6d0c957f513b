// The VGGT-Omega port against the reference: the released state_dict names
// and shapes (data/vggt_omega/vggt_omega_1b_state_dict.tsv) on the meta
// device, and every output of the reference forward pass on the dev vectors
// (data/vggt_omega/parity/dev.safetensors) to 1e-4 relative error (max abs
// error / max abs value); strict loading errors.
#include <cstdio>
#include <fstream>
#include <map>
#include <sstream>
#include <string>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <torch/torch.h>

#include "magist3r/io/safetensors.h"
#include "magist3r/nn/parity_testing.h"
#include "magist3r/nn/vggt_omega/vggt_omega_model.h"
#include "magist3r/util/check.h"

namespace magist3r::vggt_omega {
namespace {

using nn_testing::ReadStateDictTsv;
using nn_testing::RelativeError;
using nn_testing::ShapeOnlyOptions;
using nn_testing::ToTensor;

using ::testing::HasSubstr;
using ::testing::Not;

const std::string kData = std::string(MAGIST3R_SOURCE_DIR) + "/data/vggt_omega/";
const std::string kParity = kData + "parity/";
constexpr double kTolerance = 1e-4;

TEST(VggtOmegaStructure, ReleasedModelMatchesTheStateDict) {
  const auto expected = ReadStateDictTsv(kData + "vggt_omega_1b_state_dict.tsv");
  ASSERT_EQ(expected.size(), 1411u);
  VggtOmegaModel model(VggtOmegaConfig{}, ShapeOnlyOptions());
  const auto entries = StateDictShapes(*model);
  std::map<std::string, std::vector<int64_t>> got(entries.begin(), entries.end());
  ASSERT_EQ(got.size(), entries.size()) << "duplicate names";
  for (const auto& [name, shape] : expected) {
    auto it = got.find(name);
    ASSERT_TRUE(it != got.end()) << "model lacks " << name;
    EXPECT_EQ(it->second, shape) << name;
  }
  int64_t numel = 0;
  for (const auto& [name, shape] : got) {
    EXPECT_TRUE(expected.count(name)) << "model has " << name << " which the checkpoint lacks";
    int64_t n = 1;
    for (auto d : shape) n *= d;
    numel += n;
  }
  EXPECT_EQ(numel, 1144059977);  // parameters and buffers, as the .tsv header says
  std::printf("VGGT-Omega 1B: %zu tensors, %lld values\n", got.size(), static_cast<long long>(numel));
}

TEST(VggtOmegaStructure, DevModelMatchesTheDevWeights) {
  auto file = SafetensorsFile::Open(kParity + "dev.safetensors");
  VggtOmegaModel model(VggtOmegaConfig::FromFile(kParity + "dev.json"), ShapeOnlyOptions());
  std::map<std::string, std::vector<int64_t>> in_file;
  for (const auto& [name, view] : file->tensors())
    if (name.rfind("w.", 0) == 0) in_file[name.substr(2)] = view.shape;
  const auto entries = StateDictShapes(*model);
  EXPECT_EQ(entries.size(), in_file.size());
  for (const auto& [name, shape] : entries) {
    auto it = in_file.find(name);
    ASSERT_TRUE(it != in_file.end()) << name;
    EXPECT_EQ(it->second, shape) << name;
  }
}

class VggtOmegaParity : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    file_ = SafetensorsFile::Open(kParity + "dev.safetensors").release();
    model_ = new VggtOmegaModel(VggtOmegaConfig::FromFile(kParity + "dev.json"), torch::TensorOptions());
    LoadWeights(**model_, *file_, DetectWeightPrefix(*file_));
    (*model_)->eval();
  }
  static void TearDownTestSuite() {
    delete model_;
    delete file_;
  }

  void CheckCase(const std::string& name, const ForwardOptions& options) {
    torch::Tensor images = ToTensor(file_->Get("in." + name + ".images"));
    Output out = (*model_)->forward(images, options);
    const std::string p = "out." + name + ".";
    int checked = 0;
    auto check = [&](const std::string& key, const torch::Tensor& got) {
      ASSERT_TRUE(got.defined()) << key;
      const torch::Tensor want = ToTensor(file_->Get(p + key));
      ASSERT_EQ(got.sizes().vec(), want.sizes().vec()) << key;
      const double err = RelativeError(got, want);
      std::printf("  %s %-28s max rel err %.3g\n", name.c_str(), key.c_str(), err);
      EXPECT_LT(err, kTolerance) << name << " " << key;
      ++checked;
    };
    check("pose_enc", out.pose_enc);
    check("depth", out.depth);
    check("depth_conf", out.depth_conf);
    check("camera_and_register_tokens", out.camera_and_register_tokens);
    check("patch_tokens", out.patch_tokens);
    check("extrinsic", out.extrinsic);
    check("intrinsic", out.intrinsic);
    if (options.keep_layers) {
      // The cached layers 0, 2, 3, 4; layer 1 is not cached (the reference's None).
      EXPECT_EQ(out.layers.size(), 4u);
      EXPECT_FALSE(out.layers.count(1));
      EXPECT_FALSE(file_->Contains(p + "aggregator_layer1"));
      for (const auto& [k, layer] : out.layers) check("aggregator_layer" + std::to_string(k), layer);
    }
    EXPECT_EQ(checked, options.keep_layers ? 11 : 7);
  }

  static SafetensorsFile* file_;
  static VggtOmegaModel* model_;
};
SafetensorsFile* VggtOmegaParity::file_ = nullptr;
VggtOmegaModel* VggtOmegaParity::model_ = nullptr;

TEST_F(VggtOmegaParity, Case0NonSquare) {
  ForwardOptions o;
  o.keep_layers = true;
  CheckCase("case0", o);
}

TEST_F(VggtOmegaParity, Case1Square) {
  ForwardOptions o;
  o.keep_layers = true;
  CheckCase("case1", o);
}

TEST_F(VggtOmegaParity, ChunkedDenseHeadAndAttentionAgree) {
  ForwardOptions o;
  o.frames_chunk_size = 2;           // 3 frames: chunks of 2 and 1
  o.attention_chunk_bytes = 1 << 12;  // queries chunked in attention
  CheckCase("case0", o);
}

// Several agents' windows in one forward pass (ForwardOptions::windows, the
// reference's batch axis): each window's outputs are those of the window run
// alone; a window never sees another's frames.
TEST_F(VggtOmegaParity, BatchedWindowsEqualWindowsRunAlone) {
  torch::NoGradGuard no_grad;
  const torch::Tensor a = ToTensor(file_->Get("in.case0.images"));  // [3, 3, 48, 80]
  const torch::Tensor b = (a.flip(0) * 0.7 + 0.1).contiguous();     // another window, same size
  ForwardOptions one;
  const Output oa = (*model_)->forward(a, one), ob = (*model_)->forward(b, one);
  ForwardOptions two;
  two.windows = 2;
  const Output ab = (*model_)->forward(torch::cat({a, b}, 0), two);
  auto expect = [&](const char* name, const torch::Tensor& batched, const torch::Tensor& x, const torch::Tensor& y) {
    const torch::Tensor want = torch::cat({x, y}, 0);
    ASSERT_EQ(batched.sizes(), want.sizes()) << name;
    EXPECT_LT(RelativeError(batched, want), 1e-5) << name;
  };
  expect("pose_enc", ab.pose_enc, oa.pose_enc, ob.pose_enc);
  expect("depth", ab.depth, oa.depth, ob.depth);
  expect("depth_conf", ab.depth_conf, oa.depth_conf, ob.depth_conf);
  expect("patch_tokens", ab.patch_tokens, oa.patch_tokens, ob.patch_tokens);
  expect("camera_and_register_tokens", ab.camera_and_register_tokens, oa.camera_and_register_tokens,
         ob.camera_and_register_tokens);
  // The windows do differ (else the test would prove nothing), and one long
  // window of both is not what the batch computes.
  EXPECT_GT(RelativeError(ob.depth, oa.depth), 1e-2);
  const Output joined = (*model_)->forward(torch::cat({a, b}, 0), one);
  EXPECT_GT(RelativeError(joined.pose_enc, ab.pose_enc), 1e-3);
  two.windows = 4;
  EXPECT_THROW((*model_)->forward(torch::cat({a, b}, 0), two), Error);  // 6 frames are not 4 windows
}

TEST(VggtOmegaLayers, RmsNormMatchesTheReference) {
  auto file = SafetensorsFile::Open(kParity + "dev.safetensors");
  const torch::Tensor x = ToTensor(file->Get("rmsnorm.x"));
  Norm norm("rmsnorm", x.size(-1), torch::TensorOptions());
  {
    torch::NoGradGuard no_grad;
    norm->weight.copy_(ToTensor(file->Get("rmsnorm.weight")));
  }
  EXPECT_FALSE(norm->bias.defined());
  EXPECT_LT(RelativeError(norm(x), ToTensor(file->Get("rmsnorm.out"))), 1e-6);
}

std::string LoadError(torch::nn::Module& model, const SafetensorsFile& file, const std::string& prefix) {
  try {
    LoadWeights(model, file, prefix);
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

TEST(VggtOmegaWeights, WrongOrPartialCheckpointsAreListed) {
  auto file = SafetensorsFile::Open(kParity + "dev.safetensors");
  // Dev weights with the released configuration.
  VggtOmegaModel big(VggtOmegaConfig{}, ShapeOnlyOptions());
  std::string msg = LoadError(*big, *file, "w.");
  EXPECT_THAT(msg, HasSubstr("do not match the model configuration"));
  EXPECT_THAT(msg, HasSubstr("missing ("));
  EXPECT_THAT(msg, HasSubstr("wrong shape ("));
  EXPECT_THAT(msg, HasSubstr("aggregator.camera_token: file [1, 2, 1, 32], model [1, 2, 1, 1024]"));
  EXPECT_THAT(msg, HasSubstr("missing (1052):"));
  EXPECT_THAT(msg, HasSubstr("aggregator.patch_embed.blocks.2.attn.qkv.bias [3072]"));
  EXPECT_THAT(msg, HasSubstr("... and 1012 more"));
  EXPECT_THAT(msg, HasSubstr("vggt_omega_1b_416_reproduce.pt"));
  EXPECT_THAT(msg, HasSubstr("convert_vggt_omega_checkpoint.py"));

  // A partial checkpoint: one tensor missing, one of the wrong shape, one extra.
  const VggtOmegaConfig dev = VggtOmegaConfig::FromFile(kParity + "dev.json");
  const std::string partial = ::testing::TempDir() + "/omega_partial.safetensors";
  {
    SafetensorsWriter writer;
    for (const auto& [name, view] : file->tensors()) {
      if (name.rfind("w.", 0) != 0) continue;
      if (name == "w.aggregator.rope_embed.periods") continue;
      std::vector<float> data = view.ToFloat();
      std::vector<int64_t> shape = view.shape;
      if (name == "w.dense_head.proj.bias") shape = {2, 8};
      writer.AddF32(name.substr(2), shape, data);
    }
    writer.AddF32("aggregator.frame_blocks.9.ls1.gamma", {32}, std::vector<float>(32, 1.0f));
    writer.AddF32("text_alignment_head.language_token", {1, 1, 64}, std::vector<float>(64, 0.0f));
    writer.Write(partial);
  }
  auto pfile = SafetensorsFile::Open(partial);
  EXPECT_EQ(DetectWeightPrefix(*pfile), "");
  VggtOmegaModel model(dev, torch::TensorOptions());
  msg = LoadError(*model, *pfile, "");
  EXPECT_THAT(msg, HasSubstr("missing (1):\n    aggregator.rope_embed.periods [4]"));
  EXPECT_THAT(msg, HasSubstr("wrong shape (1):\n    dense_head.proj.bias: file [2, 8], model [16]"));
  EXPECT_THAT(msg, HasSubstr("unexpected (1):\n    aggregator.frame_blocks.9.ls1.gamma [32]"));
  EXPECT_THAT(msg, Not(HasSubstr("text_alignment_head")));  // not ported: ignored
  std::remove(partial.c_str());

  // NaN weights are refused, naming the tensor.
  const std::string nan_file = ::testing::TempDir() + "/omega_nan.safetensors";
  {
    SafetensorsWriter writer;
    for (const auto& [name, view] : file->tensors()) {
      if (name.rfind("w.", 0) != 0) continue;
      std::vector<float> data = view.ToFloat();
      if (name == "w.camera_head.trunk_norm.weight") data[3] = std::nanf("");
      writer.AddF32(name, view.shape, data);
    }
    writer.Write(nan_file);
  }
  VggtOmegaModel model2(dev, torch::TensorOptions());
  EXPECT_THAT(LoadError(*model2, *SafetensorsFile::Open(nan_file), "w."),
              HasSubstr("w.camera_head.trunk_norm.weight (1 of 64 values)"));
  std::remove(nan_file.c_str());

  // Not VGGT-Omega at all.
  const std::string other = ::testing::TempDir() + "/not_omega.safetensors";
  {
    SafetensorsWriter writer;
    writer.AddF32("something.else", {1}, std::vector<float>{1});
    writer.Write(other);
  }
  try {
    DetectWeightPrefix(*SafetensorsFile::Open(other));
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_THAT(e.what(), HasSubstr("does not look like VGGT-Omega weights"));
    EXPECT_THAT(e.what(), HasSubstr("vggt_omega_1b_416_reproduce.pt"));
  }
  std::remove(other.c_str());
}

TEST(VggtOmegaWeights, RandomWeightsRunAndPeriodsAreTheReferences) {
  VggtOmegaConfig c = VggtOmegaConfig::FromFile(kParity + "dev.json");
  VggtOmegaModel model(c, torch::TensorOptions());
  RandomizeWeights(*model, 3);
  // The dev file's periods are the reference's initialisation (never perturbed).
  auto file = SafetensorsFile::Open(kParity + "dev.safetensors");
  EXPECT_LT(RelativeError(model->aggregator->rope_embed->periods,
                          ToTensor(file->Get("w.aggregator.rope_embed.periods"))), 1e-6);
  EXPECT_LT(RelativeError(model->aggregator->patch_embed->rope_embed->periods,
                          ToTensor(file->Get("w.aggregator.patch_embed.rope_embed.periods"))), 1e-6);
  Output out = model->forward(torch::rand({2, 3, 32, 48}), ForwardOptions{});
  EXPECT_EQ(out.depth.sizes().vec(), (std::vector<int64_t>{2, 32, 48, 1}));
  EXPECT_EQ(out.patch_tokens.sizes().vec(), (std::vector<int64_t>{2, 6, 64}));
  EXPECT_EQ(out.camera_and_register_tokens.sizes().vec(), (std::vector<int64_t>{2, 6, 64}));
  EXPECT_TRUE(torch::isfinite(out.depth).all().item<bool>());
}

}  // namespace
}  // namespace magist3r::vggt_omega
