#include "magist3r/io/image_io.h"

#include <cmath>
#include <fstream>
#include <limits>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

#include "io_test_util.h"
#include "magist3r/io/file_utils.h"
#include "magist3r/io/image_cv.h"

namespace magist3r {
namespace {

using testing::PatternImage;
using testing::TempDir;

TEST(ImageIo, PngRoundTripIsExact) {
  TempDir tmp;
  const RgbImage img = PatternImage(17, 9, 3);
  WriteRgbImage(tmp / "a.png", img);
  const RgbImage back = ReadRgbImage(tmp / "a.png");
  EXPECT_EQ(back.width, 17);
  EXPECT_EQ(back.height, 9);
  EXPECT_EQ(back.channels, 3);
  EXPECT_EQ(back.data, img.data);
}

TEST(ImageIo, JpegRoundTripIsClose) {
  TempDir tmp;
  const RgbImage img = PatternImage(64, 48, 1);
  WriteRgbImage(tmp / "a.jpg", img, 98);
  const RgbImage back = ReadRgbImage(tmp / "a.jpg");
  ASSERT_EQ(back.data.size(), img.data.size());
  double sum = 0;
  for (std::size_t i = 0; i < img.data.size(); ++i) sum += std::abs(img.data[i] - back.data[i]);
  EXPECT_LT(sum / img.data.size(), 3.0);
}

TEST(ImageIo, JpegCheckAcceptsProgressiveRestartMarkersAndTrailingData) {
  TempDir tmp;
  cv::Mat noise(48, 64, CV_8UC3);
  cv::randu(noise, 0, 255);
  cv::imwrite(tmp / "p.jpg", noise, {cv::IMWRITE_JPEG_PROGRESSIVE, 1});
  cv::imwrite(tmp / "r.jpg", noise, {cv::IMWRITE_JPEG_RST_INTERVAL, 1});
  EXPECT_EQ(ReadRgbImage(tmp / "p.jpg").width, 64);
  EXPECT_EQ(ReadRgbImage(tmp / "r.jpg").height, 48);
  std::ofstream(tmp / "r.jpg", std::ios::app | std::ios::binary) << "trailing bytes";
  EXPECT_EQ(ReadRgbImage(tmp / "r.jpg").height, 48);
  // Cut inside the progressive scans: rejected, though libjpeg would decode it.
  testing::TruncateFile(tmp / "p.jpg", std::filesystem::file_size(tmp / "p.jpg") * 3 / 4);
  EXPECT_FALSE(cv::imread(tmp / "p.jpg").empty());
  EXPECT_ERROR_CONTAINS(ReadRgbImage(tmp / "p.jpg"), "p.jpg", "truncated");
}

TEST(ImageIo, ChannelOrderIsRgbInMemory) {
  TempDir tmp;
  // OpenCV writes BGR: a pure red pixel is (0, 0, 255) for OpenCV.
  cv::Mat red(2, 2, CV_8UC3, cv::Scalar(0, 0, 255));
  cv::imwrite(tmp / "red.png", red);
  const RgbImage img = ReadRgbImage(tmp / "red.png");
  EXPECT_EQ(img.at(1, 1, 0), 255);
  EXPECT_EQ(img.at(1, 1, 1), 0);
  EXPECT_EQ(img.at(1, 1, 2), 0);
  // And our writer produces what OpenCV sees as red.
  RgbImage mine(2, 2, 3);
  for (int y = 0; y < 2; ++y)
    for (int x = 0; x < 2; ++x) mine.at(x, y, 0) = 255;
  WriteRgbImage(tmp / "mine.png", mine);
  const cv::Mat bgr = cv::imread(tmp / "mine.png");
  EXPECT_EQ(bgr.at<cv::Vec3b>(0, 0)[2], 255);
  EXPECT_EQ(bgr.at<cv::Vec3b>(0, 0)[0], 0);
}

TEST(ImageIo, GreyImageIsExpandedToRgb) {
  TempDir tmp;
  cv::imwrite(tmp / "g.png", cv::Mat(3, 4, CV_8UC1, cv::Scalar(77)));
  const RgbImage img = ReadRgbImage(tmp / "g.png");
  EXPECT_EQ(img.channels, 3);
  EXPECT_EQ(img.at(3, 2, 0), 77);
  EXPECT_EQ(img.at(3, 2, 2), 77);
}

TEST(ImageIo, DepthRoundTripQuantisesAndMarksInvalid) {
  TempDir tmp;
  const double scale = 6553.5;
  DepthImage d(5, 4, 1);
  for (std::size_t i = 0; i < d.data.size(); ++i) d.data[i] = 0.1f + 0.37f * i;
  d.at(0, 0) = 0;
  d.at(1, 0) = std::numeric_limits<float>::quiet_NaN();
  d.at(2, 0) = -1;
  d.at(3, 0) = 20.0f;  // > 65535 / 6553.5 = 10 m: does not fit
  EXPECT_EQ(WriteDepthPng(tmp / "d.png", d, scale), 1);
  const DepthImage back = ReadDepthPng(tmp / "d.png", scale);
  ASSERT_EQ(back.width, 5);
  ASSERT_EQ(back.height, 4);
  EXPECT_EQ(back.at(0, 0), 0);
  EXPECT_EQ(back.at(1, 0), 0);
  EXPECT_EQ(back.at(2, 0), 0);
  EXPECT_EQ(back.at(3, 0), 0);
  for (int i = 4; i < 20; ++i) {
    if (d.data[i] * scale > 65535) continue;
    EXPECT_NEAR(back.data[i], d.data[i], 0.5 / scale + 1e-6) << i;
  }
  // The file is really 16-bit, single channel, with value = round(depth * scale).
  const cv::Mat raw = cv::imread(tmp / "d.png", cv::IMREAD_UNCHANGED);
  EXPECT_EQ(raw.type(), CV_16UC1);
  EXPECT_EQ(raw.at<std::uint16_t>(1, 0), static_cast<std::uint16_t>(std::lround(d.at(0, 1) * scale)));
}

TEST(ImageIo, TumDepthScale) {
  TempDir tmp;
  cv::imwrite(tmp / "d.png", cv::Mat(2, 2, CV_16UC1, cv::Scalar(5000)));
  EXPECT_FLOAT_EQ(ReadDepthPng(tmp / "d.png", 5000).at(1, 1), 1.0f);
}

TEST(ImageIo, FloatImageRoundTripExrAndNpy) {
  TempDir tmp;
  for (int channels : {1, 3}) {
    Image<float> img(7, 5, channels);
    for (std::size_t i = 0; i < img.data.size(); ++i) img.data[i] = 1.0f / (i + 3) - 0.1f;
    for (const char* ext : {".exr", ".npy"}) {
      const std::string path = tmp / ("c" + std::to_string(channels) + ext);
      WriteFloatImage(path, img);
      const Image<float> back = ReadFloatImage(path);
      EXPECT_EQ(back.width, 7) << path;
      EXPECT_EQ(back.height, 5) << path;
      EXPECT_EQ(back.channels, channels) << path;
      EXPECT_EQ(back.data, img.data) << path;
    }
  }
}

TEST(ImageIo, NpyHeaderIsNumpyCompatible) {
  TempDir tmp;
  WriteFloatImage(tmp / "a.npy", Image<float>(3, 2, 1, 1.5f));
  const std::vector<std::uint8_t> b = ReadFileBytes(tmp / "a.npy");
  ASSERT_GT(b.size(), 10u);
  const std::size_t header_len = b[8] | (b[9] << 8);
  EXPECT_EQ((10 + header_len) % 64, 0u);
  const std::string header(b.begin() + 10, b.begin() + 10 + header_len);
  EXPECT_NE(header.find("'descr': '<f4'"), std::string::npos);
  EXPECT_NE(header.find("'shape': (2, 3)"), std::string::npos);
  EXPECT_EQ(header.back(), '\n');
  EXPECT_EQ(b.size(), 10 + header_len + 6 * 4);
}

TEST(ImageIo, ResizeRgb) {
  const RgbImage img = PatternImage(40, 20, 0);
  const RgbImage small = ResizeRgb(img, 20, 10);
  EXPECT_EQ(small.width, 20);
  EXPECT_EQ(small.height, 10);
  EXPECT_NEAR(small.at(0, 0, 2), img.at(0, 0, 2), 1);
}

TEST(ImageIoErrors, MissingFileNamesIt) {
  TempDir tmp;
  EXPECT_ERROR_CONTAINS(ReadRgbImage(tmp / "nope.jpg"), "nope.jpg", "not found");
  EXPECT_ERROR_CONTAINS(ReadDepthPng(tmp / "nope.png", 1000), "nope.png", "not found");
  EXPECT_ERROR_CONTAINS(ReadFloatImage(tmp / "nope.exr"), "nope.exr", "not found");
  EXPECT_ERROR_CONTAINS(ReadFloatImage(tmp / "nope.npy"), "nope.npy", "not found");
}

TEST(ImageIoErrors, TruncatedJpegIsRejected) {
  TempDir tmp;
  WriteRgbImage(tmp / "t.jpg", PatternImage(64, 48, 2));
  ASSERT_NO_THROW(ReadRgbImage(tmp / "t.jpg"));
  const std::size_t size = std::filesystem::file_size(tmp / "t.jpg");
  testing::TruncateFile(tmp / "t.jpg", size * 2 / 3);
  EXPECT_ERROR_CONTAINS(ReadRgbImage(tmp / "t.jpg"), "t.jpg", "truncated");
  testing::TruncateFile(tmp / "t.jpg", 100);  // inside the headers
  EXPECT_ERROR_CONTAINS(ReadRgbImage(tmp / "t.jpg"), "t.jpg", "truncated");
}

TEST(ImageIoErrors, TruncatedPngAndGarbageAreRejected) {
  TempDir tmp;
  WriteRgbImage(tmp / "t.png", PatternImage(64, 48, 2));
  const std::size_t size = std::filesystem::file_size(tmp / "t.png");
  testing::TruncateFile(tmp / "t.png", size / 2);
  EXPECT_ERROR_CONTAINS(ReadRgbImage(tmp / "t.png"), "t.png", "cannot decode");
  testing::WriteText(tmp / "text.png", "this is not an image");
  EXPECT_ERROR_CONTAINS(ReadRgbImage(tmp / "text.png"), "text.png", "cannot decode");
  testing::WriteText(tmp / "empty.jpg", "");
  EXPECT_ERROR_CONTAINS(ReadRgbImage(tmp / "empty.jpg"), "empty.jpg", "empty");
}

TEST(ImageIoErrors, DepthOfTheWrongTypeNamesFileAndType) {
  TempDir tmp;
  cv::imwrite(tmp / "d8.png", cv::Mat(4, 4, CV_8UC1, cv::Scalar(9)));
  EXPECT_ERROR_CONTAINS(ReadDepthPng(tmp / "d8.png", 6553.5), "d8.png", "16-bit single-channel",
                        "found 8-bit 1-channel");
  cv::imwrite(tmp / "d16c3.png", cv::Mat(4, 4, CV_16UC3, cv::Scalar(9, 9, 9)));
  EXPECT_ERROR_CONTAINS(ReadDepthPng(tmp / "d16c3.png", 6553.5), "d16c3.png",
                        "found 16-bit 3-channel");
  cv::imwrite(tmp / "rgb.jpg", cv::Mat(4, 4, CV_8UC3, cv::Scalar(9, 9, 9)));
  EXPECT_ERROR_CONTAINS(ReadDepthPng(tmp / "rgb.jpg", 6553.5), "rgb.jpg", "found 8-bit 3-channel");
}

TEST(ImageIoErrors, BadExtensionsAndTruncatedNpy) {
  TempDir tmp;
  EXPECT_ERROR_CONTAINS(WriteRgbImage(tmp / "a.bmpx", PatternImage(2, 2, 0)), "a.bmpx",
                        "extension");
  EXPECT_ERROR_CONTAINS(WriteDepthPng(tmp / "d.jpg", DepthImage(2, 2, 1, 1.f), 1000), "d.jpg",
                        ".png");
  EXPECT_ERROR_CONTAINS(WriteFloatImage(tmp / "c.png", Image<float>(2, 2, 1)), "c.png", ".exr");
  WriteFloatImage(tmp / "c.npy", Image<float>(8, 8, 1, 2.f));
  testing::TruncateFile(tmp / "c.npy", 64 + 100);
  EXPECT_ERROR_CONTAINS(ReadFloatImage(tmp / "c.npy"), "c.npy", "truncated");
  testing::WriteText(tmp / "bad.npy", "not numpy at all");
  EXPECT_ERROR_CONTAINS(ReadFloatImage(tmp / "bad.npy"), "bad.npy", "magic");
}

TEST(ImageCv, RoundTrip) {
  const RgbImage img = PatternImage(5, 3, 1);
  const cv::Mat m = ToCvMat(img);
  EXPECT_EQ(m.type(), CV_8UC3);
  EXPECT_EQ(m.at<cv::Vec3b>(2, 4)[0], img.at(4, 2, 0));
  EXPECT_EQ(RgbFromCvMat(m).data, img.data);
}

}  // namespace
}  // namespace magist3r
