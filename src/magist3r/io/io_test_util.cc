#include "io_test_util.h"

#include <fstream>
#include <random>

#include "magist3r/util/check.h"

namespace fs = std::filesystem;

namespace magist3r::testing {

TempDir::TempDir() {
  std::random_device rd;
  const fs::path base = fs::temp_directory_path();
  for (int attempt = 0; attempt < 100; ++attempt) {
    const fs::path p = base / ("magist3r_io_test_" + std::to_string(rd()));
    std::error_code ec;
    if (fs::create_directory(p, ec)) {
      path_ = p;
      return;
    }
  }
  MAGIST3R_CHECK(false, "cannot create a temporary folder in ", base.string());
}

TempDir::~TempDir() {
  std::error_code ec;
  fs::remove_all(path_, ec);
}

RgbImage PatternImage(int width, int height, int seed) {
  RgbImage img(width, height, 3);
  for (int y = 0; y < height; ++y)
    for (int x = 0; x < width; ++x) {
      img.at(x, y, 0) = static_cast<std::uint8_t>((x * 255) / std::max(1, width - 1));
      img.at(x, y, 1) = static_cast<std::uint8_t>((y * 255) / std::max(1, height - 1));
      img.at(x, y, 2) = static_cast<std::uint8_t>((seed * 40 + 30) % 256);
    }
  return img;
}

void TruncateFile(const std::string& path, std::size_t keep) { fs::resize_file(path, keep); }

void WriteText(const std::string& path, const std::string& text) {
  fs::create_directories(fs::path(path).parent_path());
  std::ofstream out(path, std::ios::trunc);
  out << text;
  MAGIST3R_CHECK(out.good(), "cannot write ", path);
}

}  // namespace magist3r::testing
