#include "magist3r/exe/network_cli.h"

#include <algorithm>
#include <cstdio>
#include <random>

#include "magist3r/util/check.h"
#include "magist3r/util/timer.h"

namespace magist3r::cli {

std::vector<std::string> TensorCases(const SafetensorsFile& file, const std::string& path, const std::string& suffix) {
  std::vector<std::string> cases;
  const std::string prefix = "in.";
  for (const auto& name : file.Names()) {
    if (name.size() > prefix.size() + suffix.size() && name.compare(0, prefix.size(), prefix) == 0 &&
        name.compare(name.size() - suffix.size(), suffix.size(), suffix) == 0)
      cases.push_back(name.substr(prefix.size(), name.size() - prefix.size() - suffix.size()));
  }
  MAGIST3R_REQUIRE(!cases.empty(), path, ": no 'in.<case>", suffix, "' tensors");
  return cases;
}

std::vector<std::string> ImageCases(const SafetensorsFile& file, const std::string& path) {
  return TensorCases(file, path, ".images");
}

const TensorView& CaseImages(const SafetensorsFile& file, const std::string& path, const std::string& name,
                             std::int64_t max_images, const char* what) {
  const std::string tensor = "in." + name + ".images";
  const TensorView& images = file.Get(tensor);
  MAGIST3R_REQUIRE(images.shape.size() == 4 && images.shape[1] == 3, path, ": '", tensor, "' must be [", what,
                   ", 3, H, W], got ", ShapeToString(images.shape));
  MAGIST3R_REQUIRE(images.shape[0] >= 1 && images.shape[0] <= max_images && images.shape[2] >= 1 &&
                       images.shape[2] <= 8192 && images.shape[3] >= 1 && images.shape[3] <= 8192,
                   path, ": '", tensor, "' has shape ", ShapeToString(images.shape), "; at most [", max_images,
                   ", 3, 8192, 8192]");
  return images;
}

void CheckBenchSizes(const char* count_option, int count, int height, int width, int repeat) {
  MAGIST3R_REQUIRE(count > 0 && count <= 1024, count_option, " must be in [1, 1024], got ", count);
  MAGIST3R_REQUIRE(height > 0 && height <= 8192, "--height must be in [1, 8192], got ", height);
  MAGIST3R_REQUIRE(width > 0 && width <= 8192, "--width must be in [1, 8192], got ", width);
  MAGIST3R_REQUIRE(repeat > 0 && repeat <= 10000, "--repeat must be in [1, 10000], got ", repeat);
}

std::vector<float> RandomImages(int count, int height, int width) {
  std::mt19937 rng(0);
  std::uniform_real_distribution<float> uni(0.0f, 1.0f);
  std::vector<float> images(static_cast<std::size_t>(count) * 3 * height * width);
  for (auto& v : images) v = uni(rng);
  return images;
}

BenchRuns TimeRuns(int repeat, const std::function<void()>& run, const std::function<std::string(double)>& line) {
  BenchRuns r;
  r.best = 1e30;
  double total = 0;
  for (int i = 0; i < repeat; ++i) {
    Timer timer;
    run();
    const double s = timer.Seconds();
    r.best = std::min(r.best, s);
    total += s;
    std::printf("  run %d: %s\n", i + 1, line(s).c_str());
  }
  r.mean = total / std::max(repeat, 1);
  return r;
}

double Mib(std::int64_t bytes) { return static_cast<double>(bytes) / (1 << 20); }

}  // namespace magist3r::cli
