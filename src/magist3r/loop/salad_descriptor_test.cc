// The SALAD global descriptor on the dev weights (data/salad/parity): dense,
// unit norm, 1 for the same image, lower for another, the keyframe's image
// from a submap; and the option errors.
#include <cmath>
#include <string>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "magist3r/loop/global_descriptor.h"
#include "magist3r/loop/salad_descriptor.h"
#include "magist3r/util/check.h"

namespace magist3r {
namespace {

const std::string kParity = std::string(MAGIST3R_SOURCE_DIR) + "/data/salad/parity/";

RgbImage Pattern(int w, int h, int phase) {
  RgbImage im(w, h, 3);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      for (int c = 0; c < 3; ++c)
        im.at(x, y, c) = static_cast<std::uint8_t>(127 + 120 * std::sin(0.1 * (x + phase) * (c + 1) + 0.07 * y));
  return im;
}

TEST(SaladDescriptor, DenseUnitVectorsThatScoreTheSameImageOne) {
  GlobalDescriptorOptions o;
  o.name = "salad";
  o.salad.weights = kParity + "dev.safetensors";
  o.salad.config = kParity + "dev.json";
  const auto d = CreateGlobalDescriptor(o);
  EXPECT_EQ(d->name(), "salad");
  EXPECT_EQ(d->dimension(), 8 * 16 + 24);  // the dev aggregator's clusters x size + token
  const DescriptorVector a = d->ComputeFromImage(Pattern(96, 64, 0));
  const DescriptorVector b = d->ComputeFromImage(Pattern(96, 64, 40));
  ASSERT_EQ(static_cast<int>(a.values.size()), d->dimension());
  EXPECT_TRUE(a.indices.empty());
  double norm = 0;
  for (float v : a.values) norm += static_cast<double>(v) * v;
  EXPECT_NEAR(norm, 1.0, 1e-5);
  EXPECT_NEAR(d->Score(a, a), 1.0, 1e-5);
  EXPECT_LT(d->Score(a, b), d->Score(a, a));
  EXPECT_NEAR(d->Score(a, b), d->Score(b, a), 1e-12);

  // From a submap: its keyframe's image.
  Submap s;
  s.frames.resize(2);
  s.frames[1].frame = 7;
  s.keyframe = 1;
  DenseFrame dense;
  dense.frame = 7;
  dense.rgb = Pattern(96, 64, 0);
  s.dense.push_back(dense);
  const DescriptorVector k = d->Compute(s, KeyframeFeatures{});
  EXPECT_NEAR(d->Score(k, a), 1.0, 1e-6);
  s.dense.clear();
  EXPECT_THROW(d->Compute(s, KeyframeFeatures{}), Error);
}

TEST(SaladDescriptor, MissingWeightsAreNamed) {
  GlobalDescriptorOptions o;
  o.name = "salad";
  try {
    CreateGlobalDescriptor(o);
    FAIL();
  } catch (const Error& e) {
    EXPECT_THAT(e.what(), ::testing::HasSubstr("--salad-weights"));
  }
  o.salad.weights = "/nonexistent/salad.safetensors";
  try {
    CreateGlobalDescriptor(o);
    FAIL();
  } catch (const Error& e) {
    EXPECT_THAT(e.what(), ::testing::HasSubstr("/nonexistent/salad.safetensors"));
  }
}

}  // namespace
}  // namespace magist3r
