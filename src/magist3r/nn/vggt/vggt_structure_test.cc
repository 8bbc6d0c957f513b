// The model's parameter names and shapes against the released checkpoint's
// state_dict (data/vggt/vggt_1b_state_dict.tsv) and the dev weights of the
// parity vectors (data/vggt/parity/).
#include <fstream>
#include <map>
#include <sstream>
#include <string>

#include <gtest/gtest.h>
#include <torch/torch.h>

#include "magist3r/io/safetensors.h"
#include "magist3r/nn/parity_testing.h"
#include "magist3r/nn/vggt/vggt_model.h"
#include "magist3r/nn/vggt/weights.h"

namespace magist3r::vggt {
namespace {

using nn_testing::ReadStateDictTsv;
using nn_testing::ShapeOnlyOptions;

const std::string kVggtData = std::string(MAGIST3R_SOURCE_DIR) + "/data/vggt/";
const std::string kParity = kVggtData + "parity/";

TEST(VggtStructure, ReleasedModelMatchesTheStateDict) {
  const auto expected = ReadStateDictTsv(kVggtData + "vggt_1b_state_dict.tsv");
  ASSERT_EQ(expected.size(), 1797u);
  VggtModel model(VggtConfig{}, ShapeOnlyOptions());
  const auto params = ParameterShapes(*model);
  std::map<std::string, std::vector<int64_t>> got(params.begin(), params.end());
  ASSERT_EQ(got.size(), params.size()) << "duplicate parameter names";
  int64_t numel = 0, compared = 0, track = 0;
  for (const auto& [name, shape] : expected) {
    if (name.rfind("track_head.", 0) == 0) {
      ++track;
      continue;
    }
    auto it = got.find(name);
    ASSERT_TRUE(it != got.end()) << "model lacks " << name;
    EXPECT_EQ(it->second, shape) << name;
    ++compared;
  }
  for (const auto& [name, shape] : got) {
    EXPECT_TRUE(expected.count(name)) << "model has " << name << " which the checkpoint lacks";
    int64_t n = 1;
    for (auto d : shape) n *= d;
    numel += n;
  }
  EXPECT_EQ(track, 394);
  EXPECT_EQ(compared, 1797 - 394);
  EXPECT_EQ(static_cast<int64_t>(got.size()), compared);
  std::printf("VGGT-1B without track head: %lld tensors, %lld parameters\n", static_cast<long long>(compared),
              static_cast<long long>(numel));
}

TEST(VggtStructure, DevModelMatchesTheDevWeights) {
  const std::string path = kParity + "dev.safetensors";
  auto file = SafetensorsFile::Open(path);
  VggtModel model(VggtConfig::FromFile(kParity + "dev.json"), ShapeOnlyOptions());
  std::map<std::string, std::vector<int64_t>> in_file;
  for (const auto& [name, view] : file->tensors())
    if (name.rfind("w.", 0) == 0) in_file[name.substr(2)] = view.shape;
  const auto params = ParameterShapes(*model);
  EXPECT_EQ(params.size(), in_file.size());
  for (const auto& [name, shape] : params) {
    auto it = in_file.find(name);
    ASSERT_TRUE(it != in_file.end()) << name;
    EXPECT_EQ(it->second, shape) << name;
  }
}

}  // namespace
}  // namespace magist3r::vggt
