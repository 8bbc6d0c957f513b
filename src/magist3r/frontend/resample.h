// Image resampling used by point-map sources.
#pragma once

#include "magist3r/io/image.h"

namespace magist3r {

// Nearest-neighbour resize (keeps depth edges sharp; invalid stays invalid).
DepthImage ResizeDepthNearest(const DepthImage& depth, int width, int height);
// Area-averaging resize for downscaling (bilinear when upscaling).
RgbImage ResizeRgbArea(const RgbImage& rgb, int width, int height);

}  // namespace magist3r
