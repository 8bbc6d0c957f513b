// `magist3r vggt-omega` on the dev parity vectors and the preprocessing
// vectors: the command's outputs against the reference outputs, and its
// errors. (Built from nn/CMakeLists.txt with cmd_vggt_omega.cc, without the
// rest of the binary.)
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

#include "magist3r/exe/commands.h"
#include "magist3r/exe/network_cli_testing.h"
#include "magist3r/io/safetensors.h"
#include "magist3r/util/check.h"

namespace magist3r {
namespace {

using ::testing::HasSubstr;

const std::string kData = std::string(MAGIST3R_SOURCE_DIR) + "/data/vggt_omega/";
const std::string kParity = kData + "parity/";

void RunCli(std::vector<std::string> args) { cli_testing::RunCli(cli::AddVggtOmegaCommand, std::move(args)); }

std::string ErrorOf(std::vector<std::string> args) { return cli_testing::ErrorOf(cli::AddVggtOmegaCommand, std::move(args)); }

TEST(VggtOmegaCli, WritesTheReferenceLayout) {
  const std::string out = ::testing::TempDir() + "/vggt_omega_cli_out.safetensors";
  RunCli({"vggt-omega", "--weights", kParity + "dev.safetensors", "--config", kParity + "dev.json", "--input",
          kParity + "dev.safetensors", "--output", out, "--threads", "2"});
  auto got = SafetensorsFile::Open(out);
  auto want = SafetensorsFile::Open(kParity + "dev.safetensors");
  const int compared = cli_testing::ExpectOutputsMatch(*got, *want, {"case0", "case1"}, {"pose_enc", "depth", "depth_conf", "camera_and_register_tokens", "patch_tokens",
                                  "extrinsic", "intrinsic"});
  EXPECT_EQ(compared, 14);
  EXPECT_EQ(got->size(), 14u);
  std::filesystem::remove(out);
}

TEST(VggtOmegaCli, PreprocessMatchesTheReference) {
  const std::string dir = kData + "preprocess/";
  const std::string out = ::testing::TempDir() + "/vggt_omega_pre.safetensors";
  for (const std::string key : {"balanced_416", "max_size_512"}) {
    const std::string mode = key.substr(0, key.rfind('_'));
    const std::string res = key.substr(key.rfind('_') + 1);
    RunCli({"vggt-omega", "--preprocess", dir + "images/frame0.png", dir + "images/wide.png",
            dir + "images/tall.png", "--mode", mode, "--resolution", res, "--output", out});
    auto got = SafetensorsFile::Open(out);
    ASSERT_EQ(got->size(), 1u);
    const TensorView& t = got->Get("out.preprocess");
    ASSERT_EQ(t.shape.size(), 4u);
    ASSERT_EQ(t.shape[0], 3);
    const std::vector<float> v = t.ToFloat();
    const std::size_t plane = static_cast<std::size_t>(t.shape[2]) * t.shape[3];
    double max_err = 0;
    for (int s = 0; s < 3; ++s) {
      cv::Mat ref = cv::imread(dir + key + "_" + std::to_string(s) + ".png", cv::IMREAD_COLOR);  // BGR
      ASSERT_EQ(ref.rows, t.shape[2]) << key;
      ASSERT_EQ(ref.cols, t.shape[3]) << key;
      for (int y = 0; y < ref.rows; ++y)
        for (int x = 0; x < ref.cols; ++x)
          for (int b = 0; b < 3; ++b) {
            const double want = ref.at<cv::Vec3b>(y, x)[2 - b] / 255.0;
            max_err = std::max(max_err, std::abs(v[(s * 3 + b) * plane + y * ref.cols + x] - want));
          }
    }
    EXPECT_LE(max_err, 1.0 / 255 + 1e-6) << key;
  }
  std::filesystem::remove(out);
}

TEST(VggtOmegaCli, BadInputsAreClearErrors) {
  const std::string out = ::testing::TempDir() + "/vggt_omega_cli_err.safetensors";
  const std::string dev = kParity + "dev.safetensors", cfg = kParity + "dev.json";
  std::string msg = ErrorOf({"vggt-omega", "--weights", "/nonexistent/omega.safetensors", "--input", dev,
                             "--output", out});
  EXPECT_THAT(msg, HasSubstr("not found: /nonexistent/omega.safetensors"));
  EXPECT_THAT(msg, HasSubstr("vggt_omega_1b_416_reproduce.pt"));
  EXPECT_THAT(msg, HasSubstr("convert_vggt_omega_checkpoint.py"));
  msg = ErrorOf({"vggt-omega", "--input", dev, "--output", out});
  EXPECT_THAT(msg, HasSubstr("no VGGT-Omega weights given (option --weights FILE)"));
  // Dev weights with the default (released 1B) configuration.
  msg = ErrorOf({"vggt-omega", "--weights", dev, "--input", dev, "--output", out});
  EXPECT_THAT(msg, HasSubstr("do not match the model configuration"));
  EXPECT_THAT(msg, HasSubstr("aggregator.camera_token: file [1, 2, 1, 32], model [1, 2, 1, 1024]"));
  msg = ErrorOf({"vggt-omega", "--weights", dev, "--config", "/nonexistent/c.json", "--input", dev, "--output",
                 out});
  EXPECT_THAT(msg, HasSubstr("/nonexistent/c.json"));
  msg = ErrorOf({"vggt-omega", "--weights", dev, "--config", cfg, "--output", out});
  EXPECT_THAT(msg, HasSubstr("--input is required"));
  // An input without images, and one at a size that is not a multiple of the patch.
  const std::string bad = ::testing::TempDir() + "/vggt_omega_bad_in.safetensors";
  {
    SafetensorsWriter w;
    w.AddF32("images", {1, 3, 16, 16}, std::vector<float>(768, 0.5f));
    w.Write(bad);
  }
  EXPECT_THAT(ErrorOf({"vggt-omega", "--weights", dev, "--config", cfg, "--input", bad, "--output", out}),
              HasSubstr(bad + ": no 'in.<case>.images' tensors"));
  {
    SafetensorsWriter w;
    w.AddF32("in.odd.images", {1, 3, 20, 32}, std::vector<float>(1920, 0.5f));
    w.Write(bad);
  }
  msg = ErrorOf({"vggt-omega", "--weights", dev, "--config", cfg, "--input", bad, "--output", out});
  EXPECT_THAT(msg, HasSubstr("'in.odd.images'"));
  EXPECT_THAT(msg, HasSubstr("multiples of the patch size 16, got 20x32"));
  {
    SafetensorsWriter w;
    w.AddF32("in.big.images", {1, 3, 16, 16}, std::vector<float>(768, 3.0f));
    w.Write(bad);
  }
  EXPECT_THAT(ErrorOf({"vggt-omega", "--weights", dev, "--config", cfg, "--input", bad, "--output", out}),
              HasSubstr("outside [0, 1]"));
  std::filesystem::remove(bad);
  // Preprocessing.
  const std::string img = kData + "preprocess/images/frame0.png";
  EXPECT_THAT(ErrorOf({"vggt-omega", "--preprocess", "/nonexistent/a.png", "--output", out}),
              HasSubstr("image file not found: /nonexistent/a.png"));
  EXPECT_THAT(ErrorOf({"vggt-omega", "--preprocess", cfg, "--output", out}),
              HasSubstr(cfg + " is not an image"));
  EXPECT_THAT(ErrorOf({"vggt-omega", "--preprocess", img, "--mode", "crop", "--output", out}),
              HasSubstr("got \"crop\""));
  EXPECT_THAT(ErrorOf({"vggt-omega", "--preprocess", img, "--resolution", "500", "--output", out}),
              HasSubstr("--resolution must be a positive multiple of the patch size 16"));
  EXPECT_THAT(ErrorOf({"vggt-omega", "--preprocess", img, "--input", dev, "--output", out}),
              HasSubstr("--preprocess and --input are exclusive"));
  EXPECT_FALSE(std::filesystem::exists(out));
}

}  // namespace
}  // namespace magist3r
