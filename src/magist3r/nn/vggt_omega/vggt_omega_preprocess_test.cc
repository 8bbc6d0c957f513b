// The preprocessing against the reference load_and_preprocess_images
// (data/vggt_omega/preprocess/, made by scripts/make_vggt_omega_vectors.py):
// both modes at 416 and 512, three images (one wide, one tall RGBA), batch
// padding; every value within 1/255 (the reference's values are k / 255).
#include "magist3r/nn/vggt_omega/vggt_omega_preprocess.h"

#include <cmath>
#include <fstream>
#include <string>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "magist3r/util/check.h"

namespace magist3r {
namespace {

using ::testing::HasSubstr;

const std::string kDir = std::string(MAGIST3R_SOURCE_DIR) + "/data/vggt_omega/preprocess/";

// 8-bit 1, 3 or 4 channels, RGB(A) order.
Image<std::uint8_t> ReadPng(const std::string& path) {
  cv::Mat m = cv::imread(path, cv::IMREAD_UNCHANGED);
  EXPECT_FALSE(m.empty()) << path;
  cv::Mat rgb;
  cv::cvtColor(m, rgb, m.channels() == 4 ? cv::COLOR_BGRA2RGBA : cv::COLOR_BGR2RGB);
  Image<std::uint8_t> out(rgb.cols, rgb.rows, rgb.channels());
  for (int y = 0; y < rgb.rows; ++y) std::copy_n(rgb.ptr<std::uint8_t>(y), rgb.cols * rgb.channels(), out.row(y));
  return out;
}

nlohmann::json ReadJson(const std::string& path) {
  std::ifstream in(path);
  EXPECT_TRUE(in.good()) << path;
  return nlohmann::json::parse(in);
}

TEST(VggtOmegaPreprocess, MatchesTheReferenceInBothModesAndResolutions) {
  const nlohmann::json doc = ReadJson(kDir + "preprocess.json");
  std::vector<Image<std::uint8_t>> images;
  for (const auto& f : doc["images"]) images.push_back(ReadPng(kDir + "images/" + f.get<std::string>()));
  ASSERT_EQ(images.size(), 3u);
  EXPECT_EQ(images[2].channels, 4);  // the tall one is RGBA
  int cases = 0;
  for (const auto& [key, c] : doc["cases"].items()) {
    const auto mode = ParseVggtOmegaPreprocessMode(c["mode"].get<std::string>());
    const int res = c["resolution"].get<int>();
    // Each image alone: the reference's target shape.
    for (std::size_t i = 0; i < images.size(); ++i) {
      const VggtInputImage one = PreprocessForVggtOmega(images[i], mode, res);
      EXPECT_EQ(one.height, c["frame_shapes"][i][0].get<int>()) << key << " image " << i;
      EXPECT_EQ(one.width, c["frame_shapes"][i][1].get<int>()) << key << " image " << i;
    }
    const VggtInputBatch batch = PreprocessBatchForVggtOmega(images, mode, res);
    const auto shape = c["shape"];
    ASSERT_EQ(batch.frames, shape[0].get<int>()) << key;
    ASSERT_EQ(batch.height, shape[2].get<int>()) << key;
    ASSERT_EQ(batch.width, shape[3].get<int>()) << key;
    const std::size_t plane = static_cast<std::size_t>(batch.width) * batch.height;
    double max_err = 0;
    std::size_t exact = 0, total = 0;
    for (int s = 0; s < batch.frames; ++s) {
      const Image<std::uint8_t> ref = ReadPng(kDir + c["files"][s].get<std::string>());
      ASSERT_EQ(ref.width, batch.width);
      ASSERT_EQ(ref.height, batch.height);
      for (int b = 0; b < 3; ++b)
        for (int y = 0; y < ref.height; ++y)
          for (int x = 0; x < ref.width; ++x) {
            const double want = ref.at(x, y, b) / 255.0;
            const double got = batch.data[(s * 3 + b) * plane + static_cast<std::size_t>(y) * batch.width + x];
            const double e = std::abs(got - want);
            max_err = std::max(max_err, e);
            exact += e < 1e-7;
            ++total;
          }
    }
    std::printf("  %s: [%d, 3, %d, %d], max err %.3g (x255: %.2f), %.4f%% exact\n", key.c_str(), batch.frames,
                batch.height, batch.width, max_err, max_err * 255, 100.0 * exact / total);
    EXPECT_LE(max_err, 1.0 / 255 + 1e-6) << key;
    EXPECT_GE(static_cast<double>(exact) / total, 0.999) << key;
    ++cases;
  }
  EXPECT_EQ(cases, 4);
}

TEST(VggtOmegaPreprocess, TargetShapesAndCrops) {
  int w = 0, h = 0;
  // A 4:3 frame at the pipeline's 416: 26^2 = 676 patches at aspect 0.75.
  VggtOmegaTargetShape(640, 480, VggtOmegaPreprocessMode::kBalanced, 416, 16, &w, &h);
  EXPECT_EQ(w, 480);
  EXPECT_EQ(h, 368);
  VggtOmegaTargetShape(640, 480, VggtOmegaPreprocessMode::kMaxSize, 416, 16, &w, &h);
  EXPECT_EQ(w, 416);
  EXPECT_EQ(h, 320);
  VggtOmegaTargetShape(480, 640, VggtOmegaPreprocessMode::kMaxSize, 512, 16, &w, &h);
  EXPECT_EQ(w, 384);
  EXPECT_EQ(h, 512);
  int left = 0, top = 0, cw = 0, ch = 0;
  VggtOmegaAspectCrop(900, 300, &left, &top, &cw, &ch);  // aspect 1/3 -> 600 wide
  EXPECT_EQ(cw, 600);
  EXPECT_EQ(left, 150);
  EXPECT_EQ(ch, 300);
  VggtOmegaAspectCrop(100, 301, &left, &top, &cw, &ch);  // aspect 3.01 -> 200 high
  EXPECT_EQ(ch, 200);
  EXPECT_EQ(top, 50);
  VggtOmegaAspectCrop(640, 480, &left, &top, &cw, &ch);
  EXPECT_EQ(cw, 640);
  EXPECT_EQ(ch, 480);
}

TEST(VggtOmegaPreprocess, BadArgumentsAreErrors) {
  try {
    ParseVggtOmegaPreprocessMode("crop");
    FAIL();
  } catch (const Error& e) {
    EXPECT_THAT(e.what(), HasSubstr("\"balanced\" or \"max_size\", got \"crop\""));
  }
  const Image<std::uint8_t> img(64, 48, 3, 128);
  try {
    PreprocessForVggtOmega(img, VggtOmegaPreprocessMode::kBalanced, 500);
    FAIL();
  } catch (const Error& e) {
    EXPECT_THAT(e.what(), HasSubstr("multiple of the patch size 16"));
  }
  try {
    PreprocessBatchForVggtOmega({}, VggtOmegaPreprocessMode::kBalanced, 512);
    FAIL();
  } catch (const Error& e) {
    EXPECT_THAT(e.what(), HasSubstr("at least 1 image"));
  }
}

}  // namespace
}  // namespace magist3r
