// `magist3r info`: what this build contains (library versions, threads) and
// the data it loads by default (the ORB vocabulary, loaded to check it).
#include <cstdio>
#include <string>
#include <thread>

#include <CLI/CLI.hpp>
#include <Eigen/Core>
#include <opencv2/core/version.hpp>

#include "magist3r/exe/commands.h"
#include "magist3r/loop/global_descriptor.h"
#include "magist3r/loop/orb_vocabulary.h"
#include "magist3r/util/check.h"

namespace magist3r::cli {

void AddInfoCommand(CLI::App& app) {
  auto* cmd = app.add_subcommand("info", "Print what this build contains");
  cmd->callback([] {
    std::printf("magist3r 0.1.0\n");
    std::printf("  Eigen   %d.%d.%d\n", EIGEN_WORLD_VERSION, EIGEN_MAJOR_VERSION,
                EIGEN_MINOR_VERSION);
    std::printf("  OpenCV  %s\n", CV_VERSION);
    std::printf("  threads %u\n", std::thread::hardware_concurrency());
    const std::string vocabulary = DefaultVocabularyPath();
    try {
      const OrbVocabulary voc = OrbVocabulary::Load(vocabulary);
      std::printf("  vocabulary %s (%d words)\n", vocabulary.c_str(), voc.NumWords());
    } catch (const Error& e) {
      std::printf("  vocabulary %s: %s\n", vocabulary.c_str(), e.what());
    }
  });
}

}  // namespace magist3r::cli
