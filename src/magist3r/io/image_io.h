// Reading and writing images with OpenCV (OpenCV stays out of this header).
//   RGB:   8-bit, any format OpenCV decodes (JPEG, PNG, ...); grey is expanded
//          and alpha dropped; RGB order in memory. Written as JPEG or PNG by
//          the file extension.
//   Depth: 16-bit single-channel PNG (or another 16-bit format OpenCV reads),
//          metres = value / scale, 0 = invalid.
//   Float: 32-bit float images (confidence, 1..4 channels) as OpenEXR (".exr",
//          through OpenCV) or NumPy (".npy", format 1.0, little-endian float32,
//          C order, shape (height, width) or (height, width, channels)).
// Every function throws magist3r::Error naming the file and the problem: a
// missing file, an image that does not decode or is truncated (JPEGs are
// checked for a complete marker structure, since libjpeg would otherwise
// return a grey-filled partial image), a depth image of the wrong type.
#pragma once

#include <string>

#include "magist3r/geometry/camera.h"
#include "magist3r/io/image.h"

namespace magist3r {

RgbImage ReadRgbImage(const std::string& path);
// ".jpg"/".jpeg" (with `jpeg_quality` 1..100) or ".png"; other extensions throw.
void WriteRgbImage(const std::string& path, const RgbImage& image, int jpeg_quality = 95);

// metres = value / scale (Replica 6553.5, TUM 5000).
DepthImage ReadDepthPng(const std::string& path, double scale);
// Writes round(depth * scale) as 16-bit PNG. Invalid depth (<= 0 or not
// finite) is written as 0. Returns the number of valid pixels that do not fit
// in 16 bits (depth * scale > 65535): they are written as 0 (invalid).
int WriteDepthPng(const std::string& path, const DepthImage& depth, double scale);

Image<float> ReadFloatImage(const std::string& path);
void WriteFloatImage(const std::string& path, const Image<float>& image);

// Resizes (area averaging when shrinking, bilinear when enlarging).
RgbImage ResizeRgb(const RgbImage& image, int width, int height);
// The image seen by camera `from`, as camera `to` with the same centre and
// orientation sees it: each pixel of `to` takes the bilinear sample where its
// ray meets `from`'s image (black outside it).
RgbImage ResampleIntoCamera(const RgbImage& image, const PinholeCamera& from, const PinholeCamera& to);

// Width and height of an image file without keeping the pixels (decodes it).
void ReadImageSize(const std::string& path, int* width, int* height);

}  // namespace magist3r
