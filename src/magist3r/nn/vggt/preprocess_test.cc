#include "magist3r/nn/vggt/preprocess.h"

#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "magist3r/util/check.h"

namespace magist3r {
namespace {

// The parity vectors made by scripts/make_vggt_vectors.py (data/vggt/README.md).
const std::string kParity = std::string(MAGIST3R_SOURCE_DIR) + "/data/vggt/parity/";

RgbImage ReadPng(const std::string& path) {
  cv::Mat bgr = cv::imread(path, cv::IMREAD_COLOR);
  EXPECT_FALSE(bgr.empty()) << path;
  cv::Mat rgb;
  cv::cvtColor(bgr, rgb, cv::COLOR_BGR2RGB);
  RgbImage out(rgb.cols, rgb.rows, 3);
  for (int y = 0; y < rgb.rows; ++y) std::copy_n(rgb.ptr<std::uint8_t>(y), rgb.cols * 3, out.row(y));
  return out;
}

// The reference output of frames 0 and 1 in `mode` ("crop", "pad"): preprocess/<mode>_<i>.png hold
// load_and_preprocess_images(...)[i] * 255 (the reference values are exactly k / 255); as the
// batch layout [frame][channel][y][x] in [0, 1].
std::vector<float> ReadReference(const std::string& mode, int want_h, int want_w) {
  std::vector<float> out;
  for (int i = 0; i < 2; ++i) {
    const RgbImage ref = ReadPng(kParity + "preprocess/" + mode + "_" + std::to_string(i) + ".png");
    EXPECT_EQ(ref.width, want_w);
    EXPECT_EQ(ref.height, want_h);
    for (int c = 0; c < 3; ++c)
      for (int y = 0; y < ref.height; ++y)
        for (int x = 0; x < ref.width; ++x) out.push_back(ref.at(x, y, c) / 255.0f);
  }
  return out;
}

void CheckAgainstReference(VggtPreprocessMode mode, const std::string& key, int want_h, int want_w) {
  const std::vector<float> want = ReadReference(key, want_h, want_w);
  // Two synthetic frames of different sizes (640x480, 800x600) with edges, fine checkers and noise.
  std::vector<RgbImage> frames = {ReadPng(kParity + "images/frame0.png"), ReadPng(kParity + "images/frame1.png")};
  ASSERT_EQ(frames[0].width, 640);
  ASSERT_EQ(frames[1].width, 800);
  const VggtInputBatch batch = PreprocessBatchForVggt(frames, mode);
  ASSERT_EQ(batch.frames, 2);
  ASSERT_EQ(batch.height, want_h);
  ASSERT_EQ(batch.width, want_w);
  ASSERT_EQ(batch.data.size(), want.size());
  double max_err = 0;
  std::size_t exact = 0;
  for (std::size_t i = 0; i < want.size(); ++i) {
    const double e = std::abs(batch.data[i] - want[i]);
    max_err = std::max(max_err, e);
    exact += e < 1e-6;
  }
  std::printf("  %s: max abs err %.3g (%.2f / 255), %.4f%% of values exact\n", key.c_str(), max_err,
              max_err * 255, 100.0 * exact / want.size());
  EXPECT_LE(max_err, 1.0 / 255 + 1e-6);
}

TEST(VggtPreprocess, CropMatchesTheReference) {
  CheckAgainstReference(VggtPreprocessMode::kCrop, "crop", 392, 518);
}

TEST(VggtPreprocess, PadMatchesTheReference) {
  CheckAgainstReference(VggtPreprocessMode::kPad, "pad", 518, 518);
}

TEST(VggtPreprocess, TargetSizes) {
  int w = 0, h = 0;
  VggtResizeTarget(640, 480, VggtPreprocessMode::kCrop, 518, &w, &h);
  EXPECT_EQ(w, 518);
  EXPECT_EQ(h, 392);
  // Portrait, crop mode: width 518, height 518 * 4 / 3 = 690.67 -> 49 * 14 = 686, then cropped to 518.
  VggtResizeTarget(480, 640, VggtPreprocessMode::kCrop, 518, &w, &h);
  EXPECT_EQ(w, 518);
  EXPECT_EQ(h, 686);
  VggtResizeTarget(480, 640, VggtPreprocessMode::kPad, 518, &w, &h);
  EXPECT_EQ(h, 518);
  EXPECT_EQ(w, 392);
  // 7 * (518 / 4) / 14 = 64.75 -> 65.
  VggtResizeTarget(4, 7, VggtPreprocessMode::kCrop, 518, &w, &h);
  EXPECT_EQ(h, 65 * 14);
  // 5 * (518 / 74) / 14 = 2.5 exactly: Python's round() gives 2 (half to even), not 3.
  VggtResizeTarget(74, 5, VggtPreprocessMode::kCrop, 518, &w, &h);
  EXPECT_EQ(h, 28);

  RgbImage portrait(480, 640, 3, 100);
  const VggtInputImage crop = PreprocessForVggt(portrait, VggtPreprocessMode::kCrop);
  EXPECT_EQ(crop.width, 518);
  EXPECT_EQ(crop.height, 518);
  const VggtInputImage pad = PreprocessForVggt(portrait, VggtPreprocessMode::kPad);
  EXPECT_EQ(pad.width, 518);
  EXPECT_EQ(pad.height, 518);
  // Padding is white, the image is 100/255 (a constant image stays constant).
  EXPECT_FLOAT_EQ(pad.chw[0], 1.0f);
  EXPECT_FLOAT_EQ(pad.chw[259 * 518 + 259], 100 / 255.0f);
  EXPECT_FLOAT_EQ(crop.chw[0], 100 / 255.0f);
}

TEST(VggtPreprocess, RgbaIsCompositedOnWhite) {
  Image<std::uint8_t> rgba(2, 1, 4);
  rgba.data = {200, 100, 0, 255, 200, 100, 0, 0};
  const RgbImage rgb = ToRgbOnWhite(rgba);
  EXPECT_EQ(rgb.at(0, 0, 0), 200);
  EXPECT_EQ(rgb.at(0, 0, 1), 100);
  EXPECT_EQ(rgb.at(0, 0, 2), 0);
  EXPECT_EQ(rgb.at(1, 0, 0), 255);
  EXPECT_EQ(rgb.at(1, 0, 2), 255);
  rgba.data = {0, 0, 0, 128, 0, 0, 0, 0};
  // 0 * 128/255 + 255 * 127/255 = 127.
  EXPECT_EQ(ToRgbOnWhite(rgba).at(0, 0, 0), 127);
  Image<std::uint8_t> two(1, 1, 2);
  EXPECT_THROW(ToRgbOnWhite(two), Error);
  EXPECT_THROW(ParseVggtPreprocessMode("square"), Error);
  EXPECT_EQ(ParseVggtPreprocessMode("pad"), VggtPreprocessMode::kPad);
}

TEST(VggtPreprocess, ResizeKeepsConstantsAndIdentity) {
  Image<std::uint8_t> img(37, 23, 3);
  for (std::size_t i = 0; i < img.data.size(); ++i) img.data[i] = static_cast<std::uint8_t>((i * 37) % 256);
  const auto same = ResizeBicubicPil(img, 37, 23);
  EXPECT_EQ(same.data, img.data);
  Image<std::uint8_t> flat(50, 40, 3, 77);
  const auto small = ResizeBicubicPil(flat, 13, 9);
  for (auto v : small.data) EXPECT_EQ(v, 77);
  const auto big = ResizeBicubicPil(flat, 113, 91);
  for (auto v : big.data) EXPECT_EQ(v, 77);
}

}  // namespace
}  // namespace magist3r
