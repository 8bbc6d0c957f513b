// VGGT image preprocessing, torch-free (reference: vggt/utils/load_fn.py,
// load_and_preprocess_images): RGBA composited on white, resized with
// PIL-style bicubic resampling to width 518 (crop mode) or to 518 on the
// longer side (pad mode), heights/widths rounded to multiples of 14, then
// centre-cropped to at most 518 (crop) or padded with white to 518x518 (pad).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "magist3r/io/image.h"

namespace magist3r {

enum class VggtPreprocessMode { kCrop, kPad };

// "crop" / "pad"; throws naming the value otherwise.
VggtPreprocessMode ParseVggtPreprocessMode(const std::string& name);
const char* VggtPreprocessModeName(VggtPreprocessMode mode);

// Resizes an 8-bit image (any number of channels) the way Pillow's
// Image.resize(..., BICUBIC) does: separable, a = -0.5, support scaled by the
// downscale factor, fixed-point coefficients, horizontal pass then vertical
// pass, each rounded and clipped to 8 bits.
Image<std::uint8_t> ResizeBicubicPil(const Image<std::uint8_t>& in, int out_width, int out_height);
// The same with Pillow's LANCZOS (a = 3, support 3 scaled alike).
Image<std::uint8_t> ResizeLanczosPil(const Image<std::uint8_t>& in, int out_width, int out_height);

// A 1-, 3- or 4-channel 8-bit image as RGB; RGBA is composited on opaque
// white with Pillow's alpha_composite rounding.
RgbImage ToRgbOnWhite(const Image<std::uint8_t>& in);

// Network input for one frame: 3 x height x width floats in [0, 1], planar.
struct VggtInputImage {
  int width = 0;
  int height = 0;
  std::vector<float> chw;
};

// The resized size before cropping/padding, as the reference computes it.
void VggtResizeTarget(int width, int height, VggtPreprocessMode mode, int target_size, int* new_width,
                      int* new_height);

VggtInputImage PreprocessForVggt(const Image<std::uint8_t>& image, VggtPreprocessMode mode,
                                 int target_size = 518);

// Several frames as one [S, 3, H, W] block; frames of different sizes are
// padded with white to the largest (as the reference does).
struct VggtInputBatch {
  int frames = 0;
  int width = 0;
  int height = 0;
  std::vector<float> data;  // S * 3 * H * W
};
VggtInputBatch PreprocessBatchForVggt(const std::vector<Image<std::uint8_t>>& images, VggtPreprocessMode mode,
                                      int target_size = 518);

}  // namespace magist3r
