#include "magist3r/nn/vggt/preprocess.h"

#include <algorithm>
#include <cmath>

#include "magist3r/util/check.h"

namespace magist3r {
namespace {

constexpr int kPrecisionBits = 32 - 8 - 2;

double BicubicFilter(double x) {
  constexpr double a = -0.5;
  if (x < 0.0) x = -x;
  if (x < 1.0) return ((a + 2.0) * x - (a + 3.0)) * x * x + 1;
  if (x < 2.0) return (((x - 5) * x + 8) * x - 4) * a;
  return 0.0;
}

// Pillow's lanczos_filter: sinc(x) sinc(x / 3) on [-3, 3).
double SincFilter(double x) {
  if (x == 0.0) return 1.0;
  x *= M_PI;
  return std::sin(x) / x;
}
double LanczosFilter(double x) { return (-3.0 <= x && x < 3.0) ? SincFilter(x) * SincFilter(x / 3.0) : 0.0; }

struct Filter {
  double (*function)(double);
  double support;
};
constexpr Filter kBicubic{BicubicFilter, 2.0};
constexpr Filter kLanczos{LanczosFilter, 3.0};

// Pillow's precompute_coeffs + normalize_coeffs_8bpc for the whole input range.
struct Coefficients {
  int ksize = 0;
  std::vector<int> xmin, count;
  std::vector<std::int32_t> k;  // out_size * ksize, fixed point
};

Coefficients Precompute(int in_size, int out_size, const Filter& filter) {
  const double kSupport = filter.support;
  const float in0 = 0.0f, in1 = static_cast<float>(in_size);
  double scale = static_cast<double>(in1 - in0) / out_size;
  double filterscale = scale < 1.0 ? 1.0 : scale;
  const double support = kSupport * filterscale;
  Coefficients c;
  c.ksize = static_cast<int>(std::ceil(support)) * 2 + 1;
  c.xmin.resize(out_size);
  c.count.resize(out_size);
  c.k.assign(static_cast<std::size_t>(out_size) * c.ksize, 0);
  std::vector<double> w(c.ksize);
  for (int xx = 0; xx < out_size; ++xx) {
    const double center = in0 + (xx + 0.5) * scale;
    const double ss = 1.0 / filterscale;
    int xmin = static_cast<int>(center - support + 0.5);
    if (xmin < 0) xmin = 0;
    int xmax = static_cast<int>(center + support + 0.5);
    if (xmax > in_size) xmax = in_size;
    xmax -= xmin;
    double ww = 0.0;
    for (int x = 0; x < xmax; ++x) {
      w[x] = filter.function((x + xmin - center + 0.5) * ss);
      ww += w[x];
    }
    for (int x = 0; x < xmax; ++x) {
      const double kx = ww != 0.0 ? w[x] / ww : w[x];
      c.k[static_cast<std::size_t>(xx) * c.ksize + x] =
          kx < 0 ? static_cast<std::int32_t>(-0.5 + kx * (1 << kPrecisionBits))
                 : static_cast<std::int32_t>(0.5 + kx * (1 << kPrecisionBits));
    }
    c.xmin[xx] = xmin;
    c.count[xx] = xmax;
  }
  return c;
}

inline std::uint8_t Clip8(std::int32_t ss) {
  const std::int32_t v = ss >> kPrecisionBits;  // arithmetic shift, as Pillow
  return static_cast<std::uint8_t>(std::clamp(v, 0, 255));
}

}  // namespace

VggtPreprocessMode ParseVggtPreprocessMode(const std::string& name) {
  if (name == "crop") return VggtPreprocessMode::kCrop;
  if (name == "pad") return VggtPreprocessMode::kPad;
  ThrowError("VGGT preprocess mode must be \"crop\" or \"pad\", got \"", name, "\"");
}

const char* VggtPreprocessModeName(VggtPreprocessMode mode) {
  return mode == VggtPreprocessMode::kCrop ? "crop" : "pad";
}

namespace {

Image<std::uint8_t> ResizePil(const Image<std::uint8_t>& in, int out_w, int out_h, const Filter& filter) {
  MAGIST3R_REQUIRE(!in.empty() && out_w > 0 && out_h > 0, "PIL-style resize: bad sizes ", in.width, "x",
                   in.height, " -> ", out_w, "x", out_h);
  const int ch = in.channels;
  Image<std::uint8_t> src = in;
  if (out_w != in.width) {
    const Coefficients c = Precompute(in.width, out_w, filter);
    Image<std::uint8_t> tmp(out_w, in.height, ch);
    for (int y = 0; y < in.height; ++y) {
      const std::uint8_t* row = src.row(y);
      std::uint8_t* dst = tmp.row(y);
      for (int xx = 0; xx < out_w; ++xx) {
        const std::int32_t* k = &c.k[static_cast<std::size_t>(xx) * c.ksize];
        const int xmin = c.xmin[xx], n = c.count[xx];
        for (int b = 0; b < ch; ++b) {
          std::int32_t ss = 1 << (kPrecisionBits - 1);
          for (int x = 0; x < n; ++x) ss += row[(x + xmin) * ch + b] * k[x];
          dst[xx * ch + b] = Clip8(ss);
        }
      }
    }
    src = std::move(tmp);
  }
  if (out_h != in.height) {
    const Coefficients c = Precompute(in.height, out_h, filter);
    Image<std::uint8_t> tmp(src.width, out_h, ch);
    for (int yy = 0; yy < out_h; ++yy) {
      const std::int32_t* k = &c.k[static_cast<std::size_t>(yy) * c.ksize];
      const int ymin = c.xmin[yy], n = c.count[yy];
      std::uint8_t* dst = tmp.row(yy);
      for (int i = 0; i < src.width * ch; ++i) {
        std::int32_t ss = 1 << (kPrecisionBits - 1);
        for (int y = 0; y < n; ++y) ss += src.row(y + ymin)[i] * k[y];
        dst[i] = Clip8(ss);
      }
    }
    src = std::move(tmp);
  }
  return src;
}

}  // namespace

Image<std::uint8_t> ResizeBicubicPil(const Image<std::uint8_t>& in, int out_w, int out_h) {
  return ResizePil(in, out_w, out_h, kBicubic);
}

Image<std::uint8_t> ResizeLanczosPil(const Image<std::uint8_t>& in, int out_w, int out_h) {
  return ResizePil(in, out_w, out_h, kLanczos);
}

RgbImage ToRgbOnWhite(const Image<std::uint8_t>& in) {
  MAGIST3R_REQUIRE(in.channels == 1 || in.channels == 3 || in.channels == 4,
                   "VGGT preprocessing needs a 1-, 3- or 4-channel image, got ", in.channels, " channels");
  if (in.channels == 3) return in;
  RgbImage out(in.width, in.height, 3);
  for (std::size_t i = 0; i < in.num_pixels(); ++i) {
    if (in.channels == 1) {
      out.data[3 * i] = out.data[3 * i + 1] = out.data[3 * i + 2] = in.data[i];
      continue;
    }
    // Pillow's alpha_composite of the pixel over opaque white (PRECISION_BITS 7).
    const std::uint32_t a = in.data[4 * i + 3];
    const std::uint32_t blend = 255u * (255u - a);
    const std::uint32_t outa255 = a * 255u + blend;
    const std::uint32_t coef1 = a * 255u * 255u * (1u << 7) / outa255;
    const std::uint32_t coef2 = 255u * (1u << 7) - coef1;
    for (int b = 0; b < 3; ++b) {
      const std::uint32_t tmp = in.data[4 * i + b] * coef1 + 255u * coef2 + (0x80u << 7);
      out.data[3 * i + b] = static_cast<std::uint8_t>((((tmp >> 8) + tmp) >> 8) >> 7);
    }
  }
  return out;
}

void VggtResizeTarget(int width, int height, VggtPreprocessMode mode, int target, int* new_width,
                      int* new_height) {
  // Python's round() is round-half-to-even, like nearbyint in the default mode.
  auto round14 = [](double v) { return static_cast<int>(std::nearbyint(v / 14.0)) * 14; };
  if (mode == VggtPreprocessMode::kPad && width < height) {
    *new_height = target;
    *new_width = round14(width * (static_cast<double>(target) / height));
  } else {
    *new_width = target;
    *new_height = round14(height * (static_cast<double>(target) / width));
  }
}

VggtInputImage PreprocessForVggt(const Image<std::uint8_t>& image, VggtPreprocessMode mode, int target) {
  MAGIST3R_REQUIRE(!image.empty(), "VGGT preprocessing: empty image");
  const RgbImage rgb = ToRgbOnWhite(image);
  int nw = 0, nh = 0;
  VggtResizeTarget(rgb.width, rgb.height, mode, target, &nw, &nh);
  MAGIST3R_REQUIRE(nw > 0 && nh > 0, "VGGT preprocessing: image ", rgb.width, "x", rgb.height,
                   " is too thin to resize");
  const RgbImage resized = (nw == rgb.width && nh == rgb.height) ? rgb : ResizeBicubicPil(rgb, nw, nh);
  int top = 0, out_h = nh, out_w = nw, pad_top = 0, pad_left = 0;
  if (mode == VggtPreprocessMode::kCrop && nh > target) {
    top = (nh - target) / 2;
    out_h = target;
  }
  if (mode == VggtPreprocessMode::kPad) {
    pad_top = (target - nh) / 2;
    pad_left = (target - nw) / 2;
    out_h = std::max(target, nh);
    out_w = std::max(target, nw);
  }
  VggtInputImage out;
  out.width = out_w;
  out.height = out_h;
  out.chw.assign(static_cast<std::size_t>(3) * out_w * out_h, 1.0f);
  const std::size_t plane = static_cast<std::size_t>(out_w) * out_h;
  const int rows = mode == VggtPreprocessMode::kCrop ? out_h : nh;
  for (int y = 0; y < rows; ++y) {
    const std::uint8_t* src = resized.row(y + top);
    for (int x = 0; x < nw; ++x)
      for (int b = 0; b < 3; ++b)
        out.chw[b * plane + static_cast<std::size_t>(y + pad_top) * out_w + x + pad_left] =
            src[3 * x + b] / 255.0f;
  }
  return out;
}

VggtInputBatch PreprocessBatchForVggt(const std::vector<Image<std::uint8_t>>& images, VggtPreprocessMode mode,
                                      int target) {
  MAGIST3R_REQUIRE(!images.empty(), "VGGT preprocessing: at least one image is required");
  std::vector<VggtInputImage> frames;
  VggtInputBatch batch;
  for (const auto& im : images) {
    frames.push_back(PreprocessForVggt(im, mode, target));
    batch.width = std::max(batch.width, frames.back().width);
    batch.height = std::max(batch.height, frames.back().height);
  }
  batch.frames = static_cast<int>(frames.size());
  const std::size_t plane = static_cast<std::size_t>(batch.width) * batch.height;
  batch.data.assign(batch.frames * 3 * plane, 1.0f);
  for (int s = 0; s < batch.frames; ++s) {
    const auto& f = frames[s];
    const int pad_top = (batch.height - f.height) / 2, pad_left = (batch.width - f.width) / 2;
    const std::size_t fplane = static_cast<std::size_t>(f.width) * f.height;
    for (int b = 0; b < 3; ++b)
      for (int y = 0; y < f.height; ++y)
        std::copy_n(&f.chw[b * fplane + static_cast<std::size_t>(y) * f.width], f.width,
                    &batch.data[(s * 3 + b) * plane + static_cast<std::size_t>(y + pad_top) * batch.width +
                                pad_left]);
  }
  return batch;
}

}  // namespace magist3r
