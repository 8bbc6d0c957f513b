#include "magist3r/frontend/resample.h"

#include <cmath>

#include <opencv2/imgproc.hpp>

#include "magist3r/util/check.h"

namespace magist3r {

DepthImage ResizeDepthNearest(const DepthImage& depth, int width, int height) {
  MAGIST3R_CHECK(depth.channels == 1 && width > 0 && height > 0);
  if (depth.width == width && depth.height == height) return depth;
  DepthImage out(width, height, 1, 0.f);
  const double sx = static_cast<double>(depth.width) / width;
  const double sy = static_cast<double>(depth.height) / height;
  for (int v = 0; v < height; ++v) {
    const int y = std::min(depth.height - 1, static_cast<int>(std::floor((v + 0.5) * sy)));
    for (int u = 0; u < width; ++u) {
      const int x = std::min(depth.width - 1, static_cast<int>(std::floor((u + 0.5) * sx)));
      out.at(u, v) = depth.at(x, y);
    }
  }
  return out;
}

RgbImage ResizeRgbArea(const RgbImage& rgb, int width, int height) {
  MAGIST3R_CHECK(rgb.channels == 3 && width > 0 && height > 0);
  if (rgb.width == width && rgb.height == height) return rgb;
  const cv::Mat src(rgb.height, rgb.width, CV_8UC3, const_cast<std::uint8_t*>(rgb.data.data()));
  RgbImage out(width, height, 3);
  cv::Mat dst(height, width, CV_8UC3, out.data.data());
  const bool down = width < rgb.width;
  cv::resize(src, dst, cv::Size(width, height), 0, 0, down ? cv::INTER_AREA : cv::INTER_LINEAR);
  return out;
}

}  // namespace magist3r
