// Helpers of the networks' parity and structure tests (header-only, tests
// only). They live here rather than in the test-support library
// (src/magist3r/testing/) because they use torch, which only nn/ may include.
#pragma once

#include <algorithm>
#include <cstdio>
#include <cstdint>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <torch/torch.h>

#include "magist3r/io/safetensors.h"
#include "magist3r/nn/torch_runtime.h"

namespace magist3r::nn_testing {

// A safetensors tensor as a float32 CPU tensor.
inline torch::Tensor ToTensor(const TensorView& view) { return nn::ToFloatTensor(view); }

// max |got - want| / max |want|: the error measure of every parity bound.
inline double RelativeError(const torch::Tensor& got, const torch::Tensor& want) {
  return nn::MaxRelativeError(got, want);
}

// `got` against the reference tensor `key` of `file`: same shape, relative
// error below `tolerance`; prints the error (the tests' logs show the margins).
inline void ExpectMatchesReference(const SafetensorsFile& file, const std::string& key, const torch::Tensor& got,
                                   double tolerance) {
  const torch::Tensor want = ToTensor(file.Get(key));
  ASSERT_EQ(got.sizes().vec(), want.sizes().vec()) << key;
  const double err = RelativeError(got, want);
  std::printf("  %-28s max rel err %.3g\n", key.c_str(), err);
  EXPECT_LT(err, tolerance) << key;
}

// A released state_dict listing: "name<TAB>(1, 2, 3)" lines, '#' comments.
inline std::map<std::string, std::vector<int64_t>> ReadStateDictTsv(const std::string& path) {
  std::ifstream in(path);
  EXPECT_TRUE(in.good()) << path;
  std::map<std::string, std::vector<int64_t>> out;
  std::string line;
  while (std::getline(in, line)) {
    if (line.empty() || line[0] == '#') continue;
    const auto tab = line.find('\t');
    EXPECT_NE(tab, std::string::npos) << line;
    std::string shape = line.substr(tab + 1);
    for (char& ch : shape)
      if (ch == '(' || ch == ')' || ch == ',') ch = ' ';
    std::istringstream ss(shape);
    std::vector<int64_t> dims;
    int64_t d;
    while (ss >> d) dims.push_back(d);
    out[line.substr(0, tab)] = dims;
  }
  return out;
}

// The meta device (allocates nothing) where this LibTorch has it, else
// uninitialised CPU memory that is never touched (so not resident).
inline torch::TensorOptions ShapeOnlyOptions() {
  try {
    torch::empty({1}, torch::TensorOptions().device(torch::kMeta));
    return torch::TensorOptions().device(torch::kMeta);
  } catch (const std::exception&) {
    return torch::TensorOptions();
  }
}

}  // namespace magist3r::nn_testing
