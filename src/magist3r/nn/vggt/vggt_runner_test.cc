#include "magist3r/nn/vggt/vggt_runner.h"

#include <algorithm>
#include <vector>
#include <cmath>
#include <string>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "magist3r/io/safetensors.h"
#include "magist3r/util/check.h"

namespace magist3r {
namespace {

using ::testing::HasSubstr;

// The parity vectors made by scripts/make_vggt_vectors.py (data/vggt/README.md).
const std::string kParity = std::string(MAGIST3R_SOURCE_DIR) + "/data/vggt/parity/";

VggtRunnerOptions DevOptions() {
  VggtRunnerOptions o;
  o.weights = kParity + "dev.safetensors";
  o.config = kParity + "dev.json";
  return o;
}

double MaxRelErr(const std::vector<float>& got, const std::vector<float>& want) {
  double err = 0, scale = 0;
  for (std::size_t i = 0; i < want.size(); ++i) {
    err = std::max(err, std::abs(static_cast<double>(got[i]) - want[i]));
    scale = std::max(scale, std::abs(static_cast<double>(want[i])));
  }
  return err / scale;
}

TEST(VggtRunner, RawOutputsMatchTheReference) {
  auto runner = VggtRunner::Create(DevOptions());
  EXPECT_EQ(runner->device(), "cpu");
  EXPECT_GT(runner->num_parameters(), 0);
  auto file = SafetensorsFile::Open(kParity + "dev.safetensors");
  const TensorView& images = file->Get("in.case0.images");
  const auto outputs = runner->RunRaw(images.ToFloat(), 3, 42, 70);
  ASSERT_EQ(outputs.size(), 7u);
  for (const auto& t : outputs) {
    const TensorView& want = file->Get("out.case0." + t.name);
    ASSERT_EQ(t.shape, want.shape) << t.name;
    EXPECT_LT(MaxRelErr(t.data, want.ToFloat()), 1e-4) << t.name;
  }
}

TEST(VggtRunner, PredictGivesConsistentFrames) {
  VggtRunnerOptions o = DevOptions();
  o.keep_tokens = true;
  auto runner = VggtRunner::Create(o);
  RgbImage frame(320, 240, 3);
  for (int y = 0; y < 240; ++y)
    for (int x = 0; x < 320; ++x)
      for (int c = 0; c < 3; ++c) frame.at(x, y, c) = static_cast<std::uint8_t>((x * 3 + y * 5 + c * 70) % 256);
  const VggtPrediction p = runner->Predict({frame});
  ASSERT_EQ(p.frames.size(), 1u);
  const VggtFrame& f = p.frames[0];
  EXPECT_EQ(f.width, 518);
  EXPECT_EQ(f.height, 392);
  EXPECT_EQ(f.image.width, 518);
  EXPECT_EQ(f.depth.width, 518);
  EXPECT_EQ(f.depth.height, 392);
  EXPECT_EQ(f.world_points.size(), 518u * 392u);
  EXPECT_GT(f.depth.at(10, 10), 0.0f);
  EXPECT_GT(f.depth_confidence.at(10, 10), 1.0f);
  EXPECT_GT(f.world_points_confidence.at(10, 10), 1.0f);
  EXPECT_DOUBLE_EQ(f.camera.cx, 259.0);
  EXPECT_DOUBLE_EQ(f.camera.cy, 196.0);
  EXPECT_NEAR(f.camera.fy, 196.0 / std::tan(f.pose_encoding[7] / 2), 1e-3);
  // cam_from_world and the predicted extrinsic are the same transform.
  EXPECT_LT((f.cam_from_world.RotationMatrix() - f.extrinsic.leftCols<3>()).norm(), 1e-5);
  EXPECT_LT((f.cam_from_world.translation - f.extrinsic.col(3)).norm(), 1e-6);
  ASSERT_EQ(p.tokens.size(), 2u);
  EXPECT_EQ(p.tokens[0].name, "camera_tokens");
  EXPECT_EQ(p.tokens[0].shape, (std::vector<std::int64_t>{1, 64}));  // 2 x embed_dim
  EXPECT_EQ(p.tokens[1].shape, (std::vector<std::int64_t>{1, 28 * 37, 64}));
  EXPECT_EQ(p.tokens[1].data.size(), 28u * 37u * 64u);
}

TEST(VggtRunner, MissingWeightsSayWhereToGetThem) {
  VggtRunnerOptions o = DevOptions();
  o.weights = "/nonexistent/vggt_1b.safetensors";
  try {
    VggtRunner::Create(o);
    FAIL();
  } catch (const Error& e) {
    EXPECT_THAT(e.what(), HasSubstr("/nonexistent/vggt_1b.safetensors"));
    EXPECT_THAT(e.what(), HasSubstr("facebook/VGGT-1B"));
    EXPECT_THAT(e.what(), HasSubstr("model.pt"));
    EXPECT_THAT(e.what(), HasSubstr("scripts/convert_vggt_checkpoint.py"));
  }
  o.weights.clear();
  EXPECT_THROW(VggtRunner::Create(o), Error);
  o = DevOptions();
  o.device = "toaster";
  EXPECT_THROW(VggtRunner::Create(o), Error);
}

TEST(VggtRunner, WrongCheckpointListsMismatches) {
  VggtRunnerOptions o = DevOptions();
  o.config.clear();  // the released 1B configuration with the dev weights
  try {
    VggtRunner::Create(o);
    FAIL();
  } catch (const Error& e) {
    EXPECT_THAT(e.what(), HasSubstr("do not match the model configuration"));
    EXPECT_THAT(e.what(), HasSubstr("wrong shape"));
  }
}

// A copy of the dev weights with `name` set to `value` everywhere.
std::string DamagedWeights(const std::string& name, float value) {
  auto file = SafetensorsFile::Open(kParity + "dev.safetensors");
  SafetensorsWriter writer;
  for (const auto& [n, view] : file->tensors()) {
    std::vector<float> v = view.ToFloat();
    if (n == name) std::fill(v.begin(), v.end(), value);
    writer.AddF32(n, view.shape, v);
  }
  const std::string path = ::testing::TempDir() + "/vggt_damaged_weights.safetensors";
  writer.Write(path);
  return path;
}

// Bad weights, or images that are not in [0, 1], stop with the cause instead
// of NaN poses and depth.
TEST(VggtRunner, NonFiniteWeightsInputsAndOutputsAreErrors) {
  VggtRunnerOptions o = DevOptions();
  o.weights = DamagedWeights("w.camera_head.pose_branch.fc2.bias", std::nanf(""));
  try {
    VggtRunner::Create(o);
    FAIL();
  } catch (const Error& e) {
    EXPECT_THAT(e.what(), HasSubstr(o.weights));
    EXPECT_THAT(e.what(), HasSubstr("NaN or infinite"));
    EXPECT_THAT(e.what(), HasSubstr("camera_head.pose_branch.fc2.bias"));
  }
  auto runner = VggtRunner::Create(DevOptions());
  const int s = 2, h = 28, w = 28;
  for (const float bad : {std::nanf(""), INFINITY, 1e30f, -5.0f}) {
    std::vector<float> images(static_cast<std::size_t>(s) * 3 * h * w, 0.5f);
    images[3 * h * w + 2 * h * w + 5 * w + 7] = bad;  // frame 1, channel 2, pixel (7, 5)
    try {
      runner->RunRaw(images, s, h, w);
      FAIL() << bad;
    } catch (const Error& e) {
      EXPECT_THAT(e.what(), HasSubstr("VGGT input images"));
      EXPECT_THAT(e.what(), HasSubstr("frame 1, channel 2, pixel (7, 5)"));
    }
  }
  // Finite but huge weights: the output overflows, and that is an error too.
  o.weights = DamagedWeights("w.depth_head.scratch.output_conv2.2.bias", 1e30f);
  auto huge = VggtRunner::Create(o);
  const std::vector<float> images(static_cast<std::size_t>(s) * 3 * h * w, 0.5f);
  try {
    huge->RunRaw(images, s, h, w);
    FAIL();
  } catch (const Error& e) {
    EXPECT_THAT(e.what(), HasSubstr("NaN or infinite values"));
    EXPECT_THAT(e.what(), HasSubstr(o.weights));
  }
}

}  // namespace
}  // namespace magist3r
