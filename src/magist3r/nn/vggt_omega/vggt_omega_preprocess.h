// VGGT-Omega image preprocessing, torch-free (reference: vggt_omega/utils/load_fn.py,
// load_and_preprocess_images): RGBA composited on white, extreme aspect ratios
// centre-cropped into [0.5, 2] (height / width), resized with Pillow's bicubic
// filter to
//   balanced: about (resolution / patch)^2 patches at the image's aspect ratio;
//   max_size: the longer side = resolution, the other rounded to the patch size;
// then, when the frames differ in size, padded with white (1.0) to the largest,
// centred. Values are bytes / 255.
#pragma once

#include <string>
#include <vector>

#include "magist3r/io/image.h"
#include "magist3r/nn/vggt/preprocess.h"

namespace magist3r {

enum class VggtOmegaPreprocessMode { kBalanced, kMaxSize };

// "balanced" / "max_size"; throws naming the value otherwise.
VggtOmegaPreprocessMode ParseVggtOmegaPreprocessMode(const std::string& name);
const char* VggtOmegaPreprocessModeName(VggtOmegaPreprocessMode mode);

// The reference's target height and width for an image of width x height
// (after the aspect-ratio crop).
void VggtOmegaTargetShape(int width, int height, VggtOmegaPreprocessMode mode, int resolution, int patch_size,
                          int* target_width, int* target_height);

// The aspect-ratio crop: the (left, top, width, height) rectangle kept.
void VggtOmegaAspectCrop(int width, int height, int* left, int* top, int* crop_width, int* crop_height);

// One frame (8-bit, 1, 3 or 4 channels): 3 x H x W floats in [0, 1].
VggtInputImage PreprocessForVggtOmega(const Image<std::uint8_t>& image, VggtOmegaPreprocessMode mode,
                                      int resolution = 512, int patch_size = 16);

// Several frames as one [S, 3, H, W] block (load_and_preprocess_images).
// Throws when `resolution` is not a positive multiple of `patch_size`, as the reference does.
VggtInputBatch PreprocessBatchForVggtOmega(const std::vector<Image<std::uint8_t>>& images,
                                           VggtOmegaPreprocessMode mode, int resolution = 512,
                                           int patch_size = 16);

}  // namespace magist3r
