// What the network commands (`vggt`, `vggt-omega`, `salad` and their
// `-bench` twins) share: the image cases of a parity-style safetensors input,
// their shape checks, and the benchmark loop with its report. Torch-free.
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "magist3r/io/safetensors.h"

namespace magist3r::cli {

// The <case> names of every "in.<case><suffix>" tensor of `file`, in file
// order; throws naming `path` and the tensor pattern when there is none.
std::vector<std::string> TensorCases(const SafetensorsFile& file, const std::string& path, const std::string& suffix);

// TensorCases(file, path, ".images").
std::vector<std::string> ImageCases(const SafetensorsFile& file, const std::string& path);

// The case's images, checked to be [N, 3, H, W] with 1 <= N <= max_images and
// 1 <= H, W <= 8192; `what` names the first axis in the message ("S" for
// frames of a window, "N" for images). Throws naming `path` and the tensor.
const TensorView& CaseImages(const SafetensorsFile& file, const std::string& path, const std::string& name,
                             std::int64_t max_images, const char* what);

// The --frames/--images, --height, --width and --repeat ranges of a benchmark.
void CheckBenchSizes(const char* count_option, int count, int height, int width, int repeat);

// Uniform random images in [0, 1], [count, 3, height, width], seed 0.
std::vector<float> RandomImages(int count, int height, int width);

struct BenchRuns {
  double best = 0, mean = 0;  // seconds
};
// Times `run` `repeat` times; prints "  run k: <line(seconds)>" for each.
BenchRuns TimeRuns(int repeat, const std::function<void()>& run, const std::function<std::string(double)>& line);

double Mib(std::int64_t bytes);

}  // namespace magist3r::cli
