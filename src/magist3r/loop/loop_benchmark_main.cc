// loop_benchmark: precision and recall of loop detection on a generated
// dataset (see docs/benchmarks.md "Loop detection").
//   loop_benchmark DATASET [--tau T] [--normalisation neighbour|absolute]
//                  [--window-size M] [--frame-stride S] [--min-overlap F]
//                  [--no-dense-check] [--vocabulary FILE] [--top-k K]
//                  [--min-inliers N] [--verbose]
#include <cstdio>
#include <cstring>
#include <string>

#include "magist3r/loop/loop_benchmark.h"
#include "magist3r/util/check.h"
#include "magist3r/util/strings.h"

int main(int argc, char** argv) {
  using namespace magist3r;
  try {
    MAGIST3R_REQUIRE(argc >= 2, "usage: loop_benchmark DATASET [options]");
    LoopBenchmarkOptions o;
    o.windows.frame_stride = 5;
    o.windows.window_size = 4;
    bool verbose = false;
    for (int i = 2; i < argc; ++i) {
      const std::string a = argv[i];
      auto next = [&]() -> std::string {
        MAGIST3R_REQUIRE(i + 1 < argc, a, " needs a value");
        return argv[++i];
      };
      if (a == "--tau") o.detector.database.tau_loop = std::stod(next());
      else if (a == "--normalisation") o.detector.database.normalisation = next();
      else if (a == "--window-size") o.windows.window_size = std::stoi(next());
      else if (a == "--frame-stride") o.windows.frame_stride = std::stoi(next());
      else if (a == "--min-overlap") o.evaluation.min_overlap = std::stod(next());
      else if (a == "--vocabulary") o.detector.descriptor.vocabulary = next();
      else if (a == "--no-dense-check") o.detector.verification.min_depth_consistency = 0;
      else if (a == "--verbose") verbose = true;
      else if (a == "--min-inliers") o.detector.verification.min_inliers = std::stoi(next());
      else if (a == "--top-k") o.detector.database.top_k = std::stoi(next());
      else ThrowError("unknown option ", a);
    }
    o.evaluation.temporal_exclusion = o.detector.database.temporal_exclusion;
    const auto dataset = OpenDataset(argv[1]);
    const LoopBenchmarkResult r = RunLoopBenchmark(*dataset, o);
    std::printf("%s", r.Report().c_str());
    if (verbose)
      for (const auto& line : r.rejections) std::printf("rejected %s\n", line.c_str());
  } catch (const Error& e) {
    std::fprintf(stderr, "loop_benchmark: error: %s\n", e.what());
    return 1;
  }
  return 0;
}
