// Plain image containers, row-major, interleaved channels. No OpenCV in this
// header: readers and writers (image_io.h) convert.
//   RgbImage:        8-bit, 3 channels, R G B order.
//   DepthImage:      float metres, z-depth along the optical axis; 0 or
//                    non-finite = invalid.
//   ConfidenceImage: float, larger = more trustworthy.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

namespace magist3r {

template <typename T>
struct Image {
  int width = 0;
  int height = 0;
  int channels = 1;
  std::vector<T> data;

  Image() = default;
  Image(int w, int h, int c = 1, T fill = T())
      : width(w), height(h), channels(c), data(static_cast<std::size_t>(w) * h * c, fill) {}

  bool empty() const { return data.empty(); }
  std::size_t num_pixels() const { return static_cast<std::size_t>(width) * height; }
  T& at(int x, int y, int c = 0) {
    return data[(static_cast<std::size_t>(y) * width + x) * channels + c];
  }
  const T& at(int x, int y, int c = 0) const {
    return data[(static_cast<std::size_t>(y) * width + x) * channels + c];
  }
  T* row(int y) { return data.data() + static_cast<std::size_t>(y) * width * channels; }
  const T* row(int y) const { return data.data() + static_cast<std::size_t>(y) * width * channels; }
};

using RgbImage = Image<std::uint8_t>;
using DepthImage = Image<float>;
using ConfidenceImage = Image<float>;

}  // namespace magist3r
