// Conversions between magist3r images and cv::Mat, for code that wants OpenCV
// algorithms (resizing, filtering). Includes OpenCV: use it only in .cc files.
#pragma once

#include <opencv2/core.hpp>

#include "magist3r/io/image.h"

namespace magist3r {

// Copies. RGB stays in RGB order (no BGR swap): swap yourself before
// handing the Mat to OpenCV functions that assume BGR (imwrite, imshow).
cv::Mat ToCvMat(const RgbImage& image);         // CV_8UC3 (or CV_8UC<channels>)
cv::Mat ToCvMat(const Image<float>& image);     // CV_32FC<channels>
RgbImage RgbFromCvMat(const cv::Mat& mat);      // CV_8UC1..4 in, same channels out
Image<float> FloatFromCvMat(const cv::Mat& mat);  // CV_32FC1..4

}  // namespace magist3r
