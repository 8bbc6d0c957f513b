#include "magist3r/exe/network_cli.h"

#include <algorithm>
#include <cstdio>
#include <fstream>
#include <random>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#ifdef MAGIST3R_HAVE_VGGT
#include "magist3r/nn/device_stats.h"
#endif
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

BenchRuns TimeRuns(int repeat, const std::function<void()>& run, const std::function<std::string(double)>& line,
                   int warmup, const std::function<void()>& sync) {
  BenchRuns r;
  r.best = 1e30;
  r.warmup = warmup;
  for (int i = 0; i < warmup; ++i) {
    Timer timer;
    run();
    if (sync) sync();
    std::printf("  warm-up %d: %.3f s (not counted)\n", i + 1, timer.Seconds());
  }
  double total = 0;
  for (int i = 0; i < repeat; ++i) {
    if (sync) sync();
    Timer timer;
    run();
    if (sync) sync();
    const double s = timer.Seconds();
    r.times.push_back(s);
    r.best = std::min(r.best, s);
    total += s;
    std::printf("  run %d: %s\n", i + 1, line(s).c_str());
  }
  r.mean = total / std::max(repeat, 1);
  return r;
}

double Mib(std::int64_t bytes) { return static_cast<double>(bytes) / (1 << 20); }

void BenchOutput::Check() const {
  MAGIST3R_REQUIRE(warmup >= 0 && warmup <= 100, "--warmup must be in [0, 100], got ", warmup);
}

void AddBenchOutputOptions(CLI::App* cmd, BenchOutput& o) {
  cmd->add_option("--warmup", o.warmup, "Untimed runs before the timed ones (GPU start-up, autotuning)")
      ->capture_default_str();
  cmd->add_option("--json", o.json, "Also write the result as one JSON object to this file");
}

std::string PeakGpuNote(const BenchRuns& runs) {
  return runs.peak_gpu_bytes >= 0 ? StrCat("; peak GPU ", Mib(runs.peak_gpu_bytes), " MiB") : std::string();
}

bool IsCudaDevice(const std::string& device) { return device.rfind("cuda", 0) == 0; }

#ifdef MAGIST3R_HAVE_VGGT
BenchRuns TimeOnDevice(const std::string& device, int repeat, int warmup, const std::function<void()>& run,
                       const std::function<std::string(double)>& line) {
  ResetPeakDeviceMemory(device);
  BenchRuns r = TimeRuns(repeat, run, line, warmup, [&] { SynchronizeDevice(device); });
  r.peak_gpu_bytes = PeakDeviceMemoryBytes(device);
  return r;
}

void WriteBenchJson(const BenchOutput& o, const std::string& network, const std::string& device,
                    const std::string& autocast, int threads, std::int64_t parameters, const std::string& inputs_json,
                    const BenchRuns& runs) {
  if (o.json.empty()) return;
  nlohmann::json j;
  j["impl"] = "magist3r";
  j["network"] = network;
  j["device"] = device;
  j["autocast"] = autocast;
  j["torch"] = TorchBuildDescription(device);
  j["threads"] = threads;
  j["parameters"] = parameters;
  j["inputs"] = nlohmann::json::parse(inputs_json);
  j["warmup"] = runs.warmup;
  j["times_s"] = runs.times;
  j["best_s"] = runs.best;
  j["mean_s"] = runs.mean;
  j["peak_rss_mib"] = Mib(PeakRssBytes());
  j["peak_gpu_mib"] = runs.peak_gpu_bytes >= 0 ? nlohmann::json(Mib(runs.peak_gpu_bytes)) : nlohmann::json(nullptr);
  std::ofstream out(o.json);
  MAGIST3R_REQUIRE(out.good(), "--json: cannot write ", o.json);
  out << j.dump(2) << "\n";
  MAGIST3R_REQUIRE(out.good(), "--json: cannot write ", o.json);
}
#endif

}  // namespace magist3r::cli
