#include "magist3r/io/image_io.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "magist3r/io/file_utils.h"
#include "magist3r/io/image_cv.h"
#include "magist3r/util/check.h"
#include "magist3r/util/strings.h"

namespace magist3r {
namespace {

std::string DescribeType(const cv::Mat& mat) {
  std::string depth;
  switch (mat.depth()) {
    case CV_8U: depth = "8-bit"; break;
    case CV_8S: depth = "8-bit signed"; break;
    case CV_16U: depth = "16-bit"; break;
    case CV_16S: depth = "16-bit signed"; break;
    case CV_32S: depth = "32-bit integer"; break;
    case CV_32F: depth = "32-bit float"; break;
    case CV_64F: depth = "64-bit float"; break;
    default: depth = "unknown-depth"; break;
  }
  return StrCat(depth, " ", mat.channels(), "-channel");
}

bool IsJpeg(const std::vector<std::uint8_t>& b) {
  return b.size() >= 3 && b[0] == 0xFF && b[1] == 0xD8 && b[2] == 0xFF;
}

// Walks the JPEG marker structure from SOI to EOI (skipping segments by their
// length and entropy-coded data up to the next marker). False if the data ends
// before EOI, i.e. the file is truncated. libjpeg itself only warns about a
// premature end and returns a grey-filled image, so this check is needed.
bool JpegIsComplete(const std::vector<std::uint8_t>& d) {
  const std::size_t n = d.size();
  std::size_t i = 2;
  while (i < n) {
    if (d[i] != 0xFF) return false;  // not a marker where one must be
    while (i < n && d[i] == 0xFF) ++i;  // fill bytes
    if (i >= n) return false;
    const std::uint8_t m = d[i++];
    if (m == 0xD9) return true;  // EOI
    if (m == 0x01 || m == 0xD8 || (m >= 0xD0 && m <= 0xD7)) continue;  // no length
    if (i + 2 > n) return false;
    const std::size_t len = (static_cast<std::size_t>(d[i]) << 8) | d[i + 1];
    if (len < 2 || i + len > n) return false;
    i += len;
    if (m != 0xDA) continue;
    // Entropy-coded data after SOS: 0xFF 0x00 is a stuffed byte, 0xFF 0xD0..D7 a
    // restart marker; any other 0xFF xx starts the next marker.
    while (true) {
      const void* p = std::memchr(d.data() + i, 0xFF, n - i);
      if (p == nullptr) return false;
      const std::size_t j = static_cast<const std::uint8_t*>(p) - d.data();
      if (j + 1 >= n) return false;
      const std::uint8_t next = d[j + 1];
      if (next == 0x00 || (next >= 0xD0 && next <= 0xD7)) {
        i = j + 2;
      } else if (next == 0xFF) {
        i = j + 1;
      } else {
        i = j;
        break;
      }
    }
  }
  return false;
}

// Decodes the file with OpenCV; throws naming the file when it is missing,
// empty, truncated or not decodable.
cv::Mat DecodeFile(const std::string& path, int flags) {
  const std::vector<std::uint8_t> bytes = ReadFileBytes(path);
  MAGIST3R_REQUIRE(!bytes.empty(), "image file is empty: ", path);
  MAGIST3R_REQUIRE(!IsJpeg(bytes) || JpegIsComplete(bytes),
                   "JPEG image is truncated (no end-of-image marker): ", path);
  cv::Mat mat;
  try {
    mat = cv::imdecode(cv::Mat(1, static_cast<int>(bytes.size()), CV_8U,
                               const_cast<std::uint8_t*>(bytes.data())),
                       flags);
  } catch (const cv::Exception& e) {
    ThrowError("cannot decode image ", path, ": ", e.what());
  }
  MAGIST3R_REQUIRE(!mat.empty(), "cannot decode image (unreadable, truncated or not an image): ",
                   path);
  return mat;
}

void EncodeToFile(const std::string& path, const cv::Mat& mat, const std::string& ext,
                  const std::vector<int>& params) {
  std::vector<std::uint8_t> buf;
  bool ok = false;
  try {
    ok = cv::imencode(ext, mat, buf, params);
  } catch (const cv::Exception& e) {
    ThrowError("cannot encode image ", path, ": ", e.what());
  }
  MAGIST3R_REQUIRE(ok, "cannot encode image ", path);
  WriteFileBytes(path, buf.data(), buf.size());
}

// --- NumPy .npy (format 1.0) ---------------------------------------------

Image<float> ReadNpy(const std::string& path) {
  const std::vector<std::uint8_t> b = ReadFileBytes(path);
  static const char kMagic[] = "\x93NUMPY";
  MAGIST3R_REQUIRE(b.size() >= 10 && std::memcmp(b.data(), kMagic, 6) == 0, path,
                   ": not a NumPy .npy file (bad magic)");
  const int major = b[6];
  std::size_t header_len = 0, offset = 0;
  if (major == 1) {
    header_len = b[8] | (static_cast<std::size_t>(b[9]) << 8);
    offset = 10;
  } else if (major == 2 || major == 3) {
    MAGIST3R_REQUIRE(b.size() >= 12, path, ": truncated .npy header");
    header_len = b[8] | (static_cast<std::size_t>(b[9]) << 8) |
                 (static_cast<std::size_t>(b[10]) << 16) | (static_cast<std::size_t>(b[11]) << 24);
    offset = 12;
  } else {
    ThrowError(path, ": unsupported .npy version ", major);
  }
  MAGIST3R_REQUIRE(offset + header_len <= b.size(), path, ": truncated .npy header");
  const std::string header(reinterpret_cast<const char*>(b.data() + offset), header_len);
  auto value_of = [&](const std::string& key) {
    const std::size_t k = header.find("'" + key + "'");
    MAGIST3R_REQUIRE(k != std::string::npos, path, ": .npy header has no '", key, "': ", header);
    const std::size_t colon = header.find(':', k);
    MAGIST3R_REQUIRE(colon != std::string::npos, path, ": bad .npy header: ", header);
    return Trim(std::string_view(header).substr(colon + 1));
  };
  const std::string descr = value_of("descr");
  const bool is_f4 = StartsWith(descr, "'<f4'");
  const bool is_f8 = StartsWith(descr, "'<f8'");
  MAGIST3R_REQUIRE(is_f4 || is_f8, path,
                   ": .npy data type must be little-endian float32 or float64 ('<f4'/'<f8'), "
                   "found ", descr.substr(0, descr.find(',')));
  MAGIST3R_REQUIRE(StartsWith(value_of("fortran_order"), "False"), path,
                   ": .npy arrays in Fortran order are not supported");
  const std::string shape_text = value_of("shape");
  MAGIST3R_REQUIRE(StartsWith(shape_text, "("), path, ": bad .npy shape: ", shape_text);
  const std::size_t close = shape_text.find(')');
  MAGIST3R_REQUIRE(close != std::string::npos, path, ": bad .npy shape: ", shape_text);
  std::vector<long long> shape;
  for (const std::string& f : Split(shape_text.substr(1, close - 1), ',')) {
    if (Trim(f).empty()) continue;
    shape.push_back(ParseInt(f, path + " (.npy shape)"));
  }
  MAGIST3R_REQUIRE(shape.size() == 2 || shape.size() == 3, path,
                   ": .npy image must have shape (height, width) or (height, width, channels), "
                   "found ", shape.size(), " dimensions");
  const long long channels = shape.size() == 3 ? shape[2] : 1;
  MAGIST3R_REQUIRE(shape[0] > 0 && shape[1] > 0 && channels >= 1 && channels <= 4, path,
                   ": bad .npy image shape ", shape_text.substr(0, close + 1));
  Image<float> image(static_cast<int>(shape[1]), static_cast<int>(shape[0]),
                     static_cast<int>(channels));
  const std::size_t count = image.data.size();
  const std::size_t data_offset = offset + header_len;
  const std::size_t elem = is_f4 ? 4 : 8;
  MAGIST3R_REQUIRE(b.size() - data_offset >= count * elem, path, ": truncated .npy data: expected ",
                   count * elem, " bytes, found ", b.size() - data_offset);
  if (is_f4) {
    std::memcpy(image.data.data(), b.data() + data_offset, count * 4);
  } else {
    for (std::size_t i = 0; i < count; ++i) {
      double v;
      std::memcpy(&v, b.data() + data_offset + 8 * i, 8);
      image.data[i] = static_cast<float>(v);
    }
  }
  return image;
}

void WriteNpy(const std::string& path, const Image<float>& image) {
  std::string header = "{'descr': '<f4', 'fortran_order': False, 'shape': (" +
                       std::to_string(image.height) + ", " + std::to_string(image.width) +
                       (image.channels > 1 ? ", " + std::to_string(image.channels) : "") + "), }";
  // Magic (6) + version (2) + length (2) + header, padded to 64 bytes, ending in '\n'.
  const std::size_t total = 10 + header.size() + 1;
  header.append((64 - total % 64) % 64, ' ');
  header.push_back('\n');
  std::vector<std::uint8_t> out;
  out.reserve(10 + header.size() + image.data.size() * 4);
  const char magic[] = "\x93NUMPY\x01\x00";
  out.insert(out.end(), magic, magic + 8);
  out.push_back(static_cast<std::uint8_t>(header.size() & 0xFF));
  out.push_back(static_cast<std::uint8_t>(header.size() >> 8));
  out.insert(out.end(), header.begin(), header.end());
  const auto* p = reinterpret_cast<const std::uint8_t*>(image.data.data());
  out.insert(out.end(), p, p + image.data.size() * sizeof(float));
  WriteFileBytes(path, out.data(), out.size());
}

void RequireImageShape(const std::string& path, int width, int height, int channels,
                       std::size_t size) {
  MAGIST3R_CHECK(width > 0 && height > 0, "writing empty image ", path);
  MAGIST3R_CHECK(size == static_cast<std::size_t>(width) * height * channels,
                 "image data size does not match its shape for ", path);
}

}  // namespace

RgbImage ReadRgbImage(const std::string& path) {
  const cv::Mat bgr = DecodeFile(path, cv::IMREAD_COLOR);
  RgbImage image(bgr.cols, bgr.rows, 3);
  cv::Mat rgb(image.height, image.width, CV_8UC3, image.data.data());  // writes into image
  cv::cvtColor(bgr, rgb, cv::COLOR_BGR2RGB);
  MAGIST3R_CHECK(rgb.data == image.data.data());
  return image;
}

void WriteRgbImage(const std::string& path, const RgbImage& image, int jpeg_quality) {
  MAGIST3R_CHECK(image.channels == 3, "WriteRgbImage needs 3 channels, got ", image.channels);
  RequireImageShape(path, image.width, image.height, 3, image.data.size());
  const std::string ext = LowerExtension(path);
  std::vector<int> params;
  if (ext == ".jpg" || ext == ".jpeg") {
    MAGIST3R_REQUIRE(jpeg_quality >= 1 && jpeg_quality <= 100,
                     "jpeg_quality must be in 1..100, got ", jpeg_quality);
    params = {cv::IMWRITE_JPEG_QUALITY, jpeg_quality};
  } else {
    MAGIST3R_REQUIRE(ext == ".png", "cannot write RGB image ", path,
                     ": extension must be .jpg, .jpeg or .png");
  }
  cv::Mat bgr;
  cv::cvtColor(ToCvMat(image), bgr, cv::COLOR_RGB2BGR);
  EncodeToFile(path, bgr, ext, params);
}

DepthImage ReadDepthPng(const std::string& path, double scale) {
  MAGIST3R_REQUIRE(std::isfinite(scale) && scale > 0, "depth scale must be positive, got ", scale,
                   " for ", path);
  const cv::Mat mat = DecodeFile(path, cv::IMREAD_UNCHANGED);
  MAGIST3R_REQUIRE(mat.type() == CV_16UC1, path,
                   ": depth image must be 16-bit single-channel, found ", DescribeType(mat));
  DepthImage depth(mat.cols, mat.rows, 1);
  const float inv = static_cast<float>(1.0 / scale);
  for (int y = 0; y < mat.rows; ++y) {
    const std::uint16_t* src = mat.ptr<std::uint16_t>(y);
    float* dst = depth.row(y);
    for (int x = 0; x < mat.cols; ++x) dst[x] = static_cast<float>(src[x]) * inv;
  }
  return depth;
}

int WriteDepthPng(const std::string& path, const DepthImage& depth, double scale) {
  MAGIST3R_REQUIRE(std::isfinite(scale) && scale > 0, "depth scale must be positive, got ", scale,
                   " for ", path);
  MAGIST3R_CHECK(depth.channels == 1, "depth must have 1 channel");
  RequireImageShape(path, depth.width, depth.height, 1, depth.data.size());
  MAGIST3R_REQUIRE(LowerExtension(path) == ".png", "cannot write depth ", path,
                   ": extension must be .png");
  cv::Mat mat(depth.height, depth.width, CV_16UC1);
  int out_of_range = 0;
  for (int y = 0; y < depth.height; ++y) {
    const float* src = depth.row(y);
    std::uint16_t* dst = mat.ptr<std::uint16_t>(y);
    for (int x = 0; x < depth.width; ++x) {
      const double d = src[x];
      std::uint16_t v = 0;
      if (std::isfinite(d) && d > 0) {
        const double q = std::round(d * scale);
        if (q > 65535.0) {
          ++out_of_range;
        } else {
          v = static_cast<std::uint16_t>(q);
        }
      }
      dst[x] = v;
    }
  }
  EncodeToFile(path, mat, ".png", {});
  return out_of_range;
}

Image<float> ReadFloatImage(const std::string& path) {
  const std::string ext = LowerExtension(path);
  if (ext == ".npy") return ReadNpy(path);
  MAGIST3R_REQUIRE(ext == ".exr", "cannot read float image ", path,
                   ": extension must be .exr or .npy");
  RequireFile(path, "image file");
  cv::Mat mat;
  try {
    mat = cv::imread(path, cv::IMREAD_UNCHANGED);
  } catch (const cv::Exception& e) {
    ThrowError("cannot decode EXR image ", path, ": ", e.what());
  }
  MAGIST3R_REQUIRE(!mat.empty(), "cannot decode EXR image (unreadable or truncated; or this "
                   "OpenCV needs OPENCV_IO_ENABLE_OPENEXR=1): ", path);
  MAGIST3R_REQUIRE(mat.depth() == CV_32F, path, ": expected a float EXR image, found ",
                   DescribeType(mat));
  if (mat.channels() == 3) cv::cvtColor(mat, mat, cv::COLOR_BGR2RGB);
  if (mat.channels() == 4) cv::cvtColor(mat, mat, cv::COLOR_BGRA2RGBA);
  return FloatFromCvMat(mat);
}

void WriteFloatImage(const std::string& path, const Image<float>& image) {
  MAGIST3R_CHECK(image.channels >= 1 && image.channels <= 4, "channels ", image.channels);
  RequireImageShape(path, image.width, image.height, image.channels, image.data.size());
  const std::string ext = LowerExtension(path);
  if (ext == ".npy") return WriteNpy(path, image);
  MAGIST3R_REQUIRE(ext == ".exr", "cannot write float image ", path,
                   ": extension must be .exr or .npy");
  cv::Mat mat = ToCvMat(image);
  if (mat.channels() == 3) cv::cvtColor(mat, mat, cv::COLOR_RGB2BGR);
  if (mat.channels() == 4) cv::cvtColor(mat, mat, cv::COLOR_RGBA2BGRA);
  bool ok = false;
  try {
    ok = cv::imwrite(path, mat, {cv::IMWRITE_EXR_TYPE, cv::IMWRITE_EXR_TYPE_FLOAT});
  } catch (const cv::Exception& e) {
    ThrowError("cannot write EXR image ", path, ": ", e.what());
  }
  MAGIST3R_REQUIRE(ok, "cannot write EXR image ", path);
}

RgbImage ResizeRgb(const RgbImage& image, int width, int height) {
  MAGIST3R_CHECK(width > 0 && height > 0 && !image.empty());
  if (width == image.width && height == image.height) return image;
  const bool shrink = width < image.width && height < image.height;
  cv::Mat out;
  cv::resize(ToCvMat(image), out, cv::Size(width, height), 0, 0,
             shrink ? cv::INTER_AREA : cv::INTER_LINEAR);
  return RgbFromCvMat(out);
}

RgbImage ResampleIntoCamera(const RgbImage& image, const PinholeCamera& from, const PinholeCamera& to) {
  MAGIST3R_CHECK(!image.empty() && image.width == from.width && image.height == from.height && to.width > 0 &&
                 to.height > 0 && from.fx > 0 && from.fy > 0 && to.fx > 0 && to.fy > 0);
  cv::Mat src = ToCvMat(image);
  PinholeCamera f = from;
  // Shrinking by much: average first (bilinear samples of a much finer image
  // alias), with the camera scaled alike (pixel centres at +0.5).
  const double sx = to.fx / from.fx, sy = to.fy / from.fy;
  if (sx < 0.9 && sy < 0.9) {
    const int w = std::max(1, static_cast<int>(std::lround(from.width * sx)));
    const int h = std::max(1, static_cast<int>(std::lround(from.height * sy)));
    cv::Mat small;
    cv::resize(src, small, cv::Size(w, h), 0, 0, cv::INTER_AREA);
    const double ax = static_cast<double>(w) / from.width, ay = static_cast<double>(h) / from.height;
    f = PinholeCamera(from.fx * ax, from.fy * ay, (from.cx + 0.5) * ax - 0.5, (from.cy + 0.5) * ay - 0.5, w, h);
    src = small;
  }
  cv::Mat map_x(to.height, to.width, CV_32FC1), map_y(to.height, to.width, CV_32FC1);
  for (int v = 0; v < to.height; ++v)
    for (int u = 0; u < to.width; ++u) {
      map_x.at<float>(v, u) = static_cast<float>(f.fx * (u - to.cx) / to.fx + f.cx);
      map_y.at<float>(v, u) = static_cast<float>(f.fy * (v - to.cy) / to.fy + f.cy);
    }
  cv::Mat out;
  cv::remap(src, out, map_x, map_y, cv::INTER_LINEAR, cv::BORDER_CONSTANT, cv::Scalar(0, 0, 0));
  return RgbFromCvMat(out);
}

void ReadImageSize(const std::string& path, int* width, int* height) {
  const cv::Mat mat = DecodeFile(path, cv::IMREAD_UNCHANGED);
  *width = mat.cols;
  *height = mat.rows;
}

}  // namespace magist3r
