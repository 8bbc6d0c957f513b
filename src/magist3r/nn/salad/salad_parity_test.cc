// The SALAD port against the reference Python outputs in
// data/salad/parity/dev.safetensors (scripts/make_salad_vectors.py): every
// output to 1e-4 relative error (max abs error / max abs value), and the names
// and shapes of the released architecture (data/salad/salad_state_dict.tsv).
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
#include "magist3r/nn/salad/salad_model.h"
#include "magist3r/nn/salad/salad_runner.h"
#include "magist3r/nn/salad/salad_weights.h"
#include "magist3r/nn/vggt/weights.h"
#include "magist3r/util/check.h"

namespace magist3r::salad {
namespace {

using nn_testing::ReadStateDictTsv;
using nn_testing::RelativeError;
using nn_testing::ShapeOnlyOptions;
using nn_testing::ToTensor;

using ::testing::HasSubstr;

const std::string kData = std::string(MAGIST3R_SOURCE_DIR) + "/data/salad/";
const std::string kParity = kData + "parity/";
constexpr double kTolerance = 1e-4;

class SaladParity : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    file_ = SafetensorsFile::Open(kParity + "dev.safetensors").release();
    const std::string prefix = DetectSaladPrefix(*file_);
    model_ = new SaladModel(SaladConfig::FromFile(kParity + "dev.json"), ReadAggregatorSizes(*file_, prefix),
                            torch::TensorOptions());
    vggt::LoadWeights(**model_, *file_, prefix, "SALAD");
    (*model_)->eval();
  }
  static void TearDownTestSuite() {
    delete model_;
    delete file_;
  }

  void Check(const std::string& key, const torch::Tensor& got) {
    nn_testing::ExpectMatchesReference(*file_, key, got, kTolerance);
  }

  void CheckOutputs(const std::string& name, const SaladOutput& out) {
    const std::string p = "out." + name + ".";
    Check(p + "descriptor", out.descriptor);
    Check(p + "patch_tokens", out.patch_tokens);
    Check(p + "cls_token", out.cls_token);
    // Unit norm, as place recognition relies on.
    EXPECT_NEAR(out.descriptor.norm(2, 1).min().item<double>(), 1.0, 1e-5);
  }

  static SafetensorsFile* file_;
  static SaladModel* model_;
};
SafetensorsFile* SaladParity::file_ = nullptr;
SaladModel* SaladParity::model_ = nullptr;

TEST_F(SaladParity, ImagesOfAnySizeThroughTheWrappersPath) {
  torch::NoGradGuard no_grad;
  for (const std::string name : {"case0", "case1"}) {
    torch::Tensor images = ToTensor(file_->Get("in." + name + ".images"));
    if (name == "case0") Check("out.case0.preprocessed", (*model_)->Preprocess(images));
    CheckOutputs(name, (*model_)->forward(images));
  }
}

TEST_F(SaladParity, NormalisedInputsOnTheEmbeddingsOwnGridAndANonSquareGrid) {
  torch::NoGradGuard no_grad;
  for (const std::string name : {"case2", "case3"}) {
    torch::Tensor x = ToTensor(file_->Get("in." + name + ".normalized"));
    // A small attention budget exercises the query chunking too.
    CheckOutputs(name, (*model_)->ForwardNormalized(x, /*attention_chunk_bytes=*/4096));
  }
}

TEST_F(SaladParity, TheRunnerGivesTheSameInBatchesOfOne) {
  SaladRunnerOptions o;
  o.weights = kParity + "dev.safetensors";
  o.config = kParity + "dev.json";
  o.batch_size = 1;
  auto runner = SaladRunner::Create(o);
  EXPECT_EQ(runner->aggregator_sizes().descriptor_dim(), 8 * 16 + 24);
  const TensorView& in = file_->Get("in.case1.images");
  SaladResult r = runner->Run(in.ToFloat(), static_cast<int>(in.shape[0]), static_cast<int>(in.shape[2]),
                              static_cast<int>(in.shape[3]));
  ASSERT_EQ(r.num_images, 2);
  EXPECT_EQ(r.grid_h, 23);
  EXPECT_EQ(r.grid_w, 23);
  Check("out.case1.descriptor", torch::from_blob(r.descriptor.data(), {2, r.descriptor_dim}).clone());
  Check("out.case1.patch_tokens",
        torch::from_blob(r.patch_tokens.data(), {2, r.grid_h * r.grid_w, r.token_dim}).clone());
}

TEST_F(SaladParity, SinkhornMarginalsAreTheReferencesAfterItsLastColumnStep) {
  // After the last (column) update every column of the plan sums to
  // exp(log_b - norm) = 1, whatever the scores; the rows only approximately.
  torch::manual_seed(3);
  torch::Tensor scores = torch::randn({2, 5, 40});
  torch::Tensor plan = torch::exp(SinkhornLogPlan(scores, torch::tensor(0.3f), 3));
  EXPECT_LT((plan.sum(1) - 1.0).abs().max().item<double>(), 1e-5);
  // Dropping the dustbin keeps each column's mass below 1.
  EXPECT_LT(plan.narrow(1, 0, 5).sum(1).max().item<double>(), 1.0);
}

TEST(SaladStructure, ReleasedArchitectureMatchesTheStateDict) {
  const auto expected = ReadStateDictTsv(kData + "salad_state_dict.tsv");
  ASSERT_EQ(expected.size(), 188u);
  SaladModel model(SaladConfig{}, SaladAggregatorSizes{}, ShapeOnlyOptions());
  const auto params = vggt::ParameterShapes(*model);
  std::map<std::string, std::vector<int64_t>> got(params.begin(), params.end());
  ASSERT_EQ(got.size(), params.size());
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
  EXPECT_EQ(numel, 87991489);
  EXPECT_EQ(SaladAggregatorSizes{}.descriptor_dim(), 8448);
}

}  // namespace
}  // namespace magist3r::salad
