// magist3r: multi-agent feed-forward 3D reconstruction from monocular RGB videos.
#include <cstdio>
#include <exception>

#include <CLI/CLI.hpp>

#include "magist3r/exe/commands.h"
#include "magist3r/util/check.h"

int main(int argc, char** argv) {
  CLI::App app{"magist3r: multi-agent 3D reconstruction from monocular RGB videos"};
  app.require_subcommand(1);
  app.set_version_flag("--version", "magist3r 0.1.0");
  magist3r::cli::AddInfoCommand(app);
  magist3r::cli::AddVggtCommand(app);
  magist3r::cli::AddVocabularyCommand(app);
  magist3r::cli::AddEvalCommand(app);
  magist3r::cli::AddSimulateCommand(app);
  magist3r::cli::AddRunCommand(app);
  magist3r::cli::AddDemoCommand(app);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  } catch (const magist3r::Error& e) {
    std::fprintf(stderr, "magist3r: error: %s\n", e.what());
    return 1;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "magist3r: unexpected error: %s\n", e.what());
    return 2;
  }
  return 0;
}
