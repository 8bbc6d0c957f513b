#include "magist3r/nn/vggt_omega/vggt_omega_preprocess.h"

#include <algorithm>
#include <cmath>

#include "magist3r/util/check.h"

namespace magist3r {
namespace {

// Python's round() and np.round() round half to even, as nearbyint does in the default mode.
int RoundHalfEven(double v) { return static_cast<int>(std::nearbyint(v)); }

}  // namespace

VggtOmegaPreprocessMode ParseVggtOmegaPreprocessMode(const std::string& name) {
  if (name == "balanced") return VggtOmegaPreprocessMode::kBalanced;
  if (name == "max_size") return VggtOmegaPreprocessMode::kMaxSize;
  ThrowError("VGGT-Omega preprocess mode must be \"balanced\" or \"max_size\", got \"", name, "\"");
}

const char* VggtOmegaPreprocessModeName(VggtOmegaPreprocessMode mode) {
  return mode == VggtOmegaPreprocessMode::kBalanced ? "balanced" : "max_size";
}

void VggtOmegaAspectCrop(int width, int height, int* left, int* top, int* crop_width, int* crop_height) {
  constexpr double kMin = 0.5, kMax = 2.0;
  const double aspect = static_cast<double>(height) / std::max(width, 1);
  *left = 0;
  *top = 0;
  *crop_width = width;
  *crop_height = height;
  if (aspect < kMin) {
    *crop_width = std::min(width, std::max(1, RoundHalfEven(height / kMin)));
    *left = std::max((width - *crop_width) / 2, 0);
  } else if (aspect > kMax) {
    *crop_height = std::min(height, std::max(1, RoundHalfEven(width * kMax)));
    *top = std::max((height - *crop_height) / 2, 0);
  }
}

void VggtOmegaTargetShape(int width, int height, VggtOmegaPreprocessMode mode, int resolution, int patch,
                          int* target_width, int* target_height) {
  const double aspect = static_cast<double>(height) / std::max(width, 1);
  if (mode == VggtOmegaPreprocessMode::kBalanced) {
    const double tokens = static_cast<double>(resolution / patch) * (resolution / patch);
    const double w_patches = std::sqrt(tokens / aspect);
    const double h_patches = tokens / w_patches;
    *target_width = std::max(1, RoundHalfEven(w_patches)) * patch;
    *target_height = std::max(1, RoundHalfEven(h_patches)) * patch;
    return;
  }
  auto round_to_patch = [&](double v) { return std::max(patch, RoundHalfEven(v / patch) * patch); };
  if (aspect >= 1.0) {
    *target_height = resolution;
    *target_width = round_to_patch(resolution / aspect);
  } else {
    *target_width = resolution;
    *target_height = round_to_patch(resolution * aspect);
  }
}

VggtInputImage PreprocessForVggtOmega(const Image<std::uint8_t>& image, VggtOmegaPreprocessMode mode,
                                      int resolution, int patch) {
  MAGIST3R_REQUIRE(!image.empty(), "VGGT-Omega preprocessing: empty image");
  MAGIST3R_REQUIRE(patch > 0, "VGGT-Omega preprocessing: patch_size must be positive");
  MAGIST3R_REQUIRE(resolution > 0 && resolution % patch == 0 && resolution <= 8192,
                   "VGGT-Omega preprocessing: the resolution must be a positive multiple of the patch size ",
                   patch, " (at most 8192), got ", resolution);
  const RgbImage rgb = ToRgbOnWhite(image);
  int left = 0, top = 0, cw = 0, ch = 0;
  VggtOmegaAspectCrop(rgb.width, rgb.height, &left, &top, &cw, &ch);
  RgbImage cropped = rgb;
  if (cw != rgb.width || ch != rgb.height) {
    cropped = RgbImage(cw, ch, 3);
    for (int y = 0; y < ch; ++y)
      std::copy_n(rgb.row(y + top) + 3 * left, 3 * cw, cropped.row(y));
  }
  int tw = 0, th = 0;
  VggtOmegaTargetShape(cw, ch, mode, resolution, patch, &tw, &th);
  const RgbImage resized = (tw == cw && th == ch) ? cropped : ResizeBicubicPil(cropped, tw, th);
  VggtInputImage out;
  out.width = tw;
  out.height = th;
  out.chw.resize(static_cast<std::size_t>(3) * tw * th);
  const std::size_t plane = static_cast<std::size_t>(tw) * th;
  for (int y = 0; y < th; ++y) {
    const std::uint8_t* src = resized.row(y);
    for (int x = 0; x < tw; ++x)
      for (int b = 0; b < 3; ++b)
        out.chw[b * plane + static_cast<std::size_t>(y) * tw + x] = src[3 * x + b] / 255.0f;
  }
  return out;
}

VggtInputBatch PreprocessBatchForVggtOmega(const std::vector<Image<std::uint8_t>>& images,
                                           VggtOmegaPreprocessMode mode, int resolution, int patch) {
  MAGIST3R_REQUIRE(!images.empty(), "VGGT-Omega preprocessing: at least 1 image is required");
  std::vector<VggtInputImage> frames;
  VggtInputBatch batch;
  for (const auto& im : images) {
    frames.push_back(PreprocessForVggtOmega(im, mode, resolution, patch));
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
