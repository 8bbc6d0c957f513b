// `magist3r info`: what this build contains (library versions, threads).
#include <cstdio>
#include <thread>

#include <CLI/CLI.hpp>
#include <Eigen/Core>
#include <opencv2/core/version.hpp>

#include "magist3r/exe/commands.h"

namespace magist3r::cli {

void AddInfoCommand(CLI::App& app) {
  auto* cmd = app.add_subcommand("info", "Print what this build contains");
  cmd->callback([] {
    std::printf("magist3r 0.1.0\n");
    std::printf("  Eigen   %d.%d.%d\n", EIGEN_WORLD_VERSION, EIGEN_MAJOR_VERSION,
                EIGEN_MINOR_VERSION);
    std::printf("  OpenCV  %s\n", CV_VERSION);
    std::printf("  threads %u\n", std::thread::hardware_concurrency());
  });
}

}  // namespace magist3r::cli
