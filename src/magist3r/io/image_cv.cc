#include "magist3r/io/image_cv.h"

#include <cstring>

#include "magist3r/util/check.h"

namespace magist3r {
namespace {

template <typename T>
cv::Mat ToMat(const Image<T>& image, int depth) {
  MAGIST3R_CHECK(image.channels >= 1 && image.channels <= 4, "channels ", image.channels);
  MAGIST3R_CHECK(image.data.size() == image.num_pixels() * image.channels);
  cv::Mat mat(image.height, image.width, CV_MAKETYPE(depth, image.channels));
  for (int y = 0; y < image.height; ++y)
    std::memcpy(mat.ptr(y), image.row(y), sizeof(T) * image.width * image.channels);
  return mat;
}

template <typename T>
Image<T> FromMat(const cv::Mat& mat, int depth) {
  MAGIST3R_CHECK(mat.depth() == depth && mat.channels() >= 1 && mat.channels() <= 4,
                 "unexpected cv::Mat type ", mat.type());
  Image<T> image(mat.cols, mat.rows, mat.channels());
  for (int y = 0; y < mat.rows; ++y)
    std::memcpy(image.row(y), mat.ptr(y), sizeof(T) * image.width * image.channels);
  return image;
}

}  // namespace

cv::Mat ToCvMat(const RgbImage& image) { return ToMat(image, CV_8U); }
cv::Mat ToCvMat(const Image<float>& image) { return ToMat(image, CV_32F); }
RgbImage RgbFromCvMat(const cv::Mat& mat) { return FromMat<std::uint8_t>(mat, CV_8U); }
Image<float> FloatFromCvMat(const cv::Mat& mat) { return FromMat<float>(mat, CV_32F); }

}  // namespace magist3r
