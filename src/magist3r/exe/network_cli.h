// What the network commands (`vggt`, `vggt-omega`, `salad` and their
// `-bench` twins) share: the image cases of a parity-style safetensors input,
// their shape checks, and the benchmark loop with its report. Torch-free.
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "magist3r/io/safetensors.h"

namespace CLI {
class App;
}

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
  std::vector<double> times;  // every timed run
  int warmup = 0;
  std::int64_t peak_gpu_bytes = -1;  // TimeOnDevice: the device's peak (-1: no counter)
};
// Times `run` `repeat` times after `warmup` untimed runs; prints
// "  run k: <line(seconds)>" for each timed run. `sync` (if set) runs before
// the clock starts and before it stops: a device's queued work (CUDA) is
// counted in the run it belongs to.
BenchRuns TimeRuns(int repeat, const std::function<void()>& run, const std::function<std::string(double)>& line,
                   int warmup = 0, const std::function<void()>& sync = {});

// The options every `-bench` command shares: untimed warm-up runs and a JSON
// record of the result (the reference scripts write the same record, so that
// scripts/device_check.sh can set the two side by side).
struct BenchOutput {
  int warmup = 0;
  std::string json;  // path; empty = none

  void Check() const;
};
void AddBenchOutputOptions(CLI::App* cmd, BenchOutput& o);

// "; peak GPU N MiB" when the runs have a GPU peak, else "".
std::string PeakGpuNote(const BenchRuns& runs);

// Whether a torch device name is a CUDA one ("cuda", "cuda:1").
bool IsCudaDevice(const std::string& device);

#ifdef MAGIST3R_HAVE_VGGT
// TimeRuns on a torch device (nn/device_stats.h): the peak memory counter
// reset first, the device synchronised around every run, its peak read at
// the end into peak_gpu_bytes.
BenchRuns TimeOnDevice(const std::string& device, int repeat, int warmup, const std::function<void()>& run,
                       const std::function<std::string(double)>& line);

// Writes {"impl": "magist3r", "network", "device", "autocast", "torch",
// "threads", "parameters", "inputs", "warmup", "times_s", "best_s", "mean_s",
// "peak_rss_mib", "peak_gpu_mib" (null where there is no counter)} to o.json
// when set. `inputs_json` is a JSON object ("{\"frames\": 10, ...}").
void WriteBenchJson(const BenchOutput& o, const std::string& network, const std::string& device,
                    const std::string& autocast, int threads, std::int64_t parameters, const std::string& inputs_json,
                    const BenchRuns& runs);
#endif

double Mib(std::int64_t bytes);

}  // namespace magist3r::cli
