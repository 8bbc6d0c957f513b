// magist3r: multi-agent feed-forward 3D reconstruction from monocular RGB videos.
#include <cstdio>
#include <cstring>
#include <exception>
#include <new>
#include <string>

#include <CLI/CLI.hpp>

#include "magist3r/exe/commands.h"
#include "magist3r/util/check.h"

namespace {

// "magist3r run" for the subcommand that was given, else "magist3r".
std::string CommandName(const CLI::App& app) {
  for (const CLI::App* sub : app.get_subcommands()) return "magist3r " + sub->get_name();
  return "magist3r";
}

// The arguments as one line for messages (at most ~300 characters).
std::string Arguments(int argc, char** argv) {
  std::string s;
  for (int i = 1; i < argc; ++i) {
    if (i > 1) s += ' ';
    s += argv[i];
    if (s.size() > 300) return s.substr(0, 300) + " ...";
  }
  return s;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"magist3r: multi-agent 3D reconstruction from monocular RGB videos"};
  app.require_subcommand(1);
  app.set_version_flag("--version", "magist3r 0.1.0");
#ifndef MAGIST3R_NETWORKS_ONLY
  magist3r::cli::AddInfoCommand(app);
#endif
  magist3r::cli::AddVggtCommand(app);
  magist3r::cli::AddSaladCommand(app);
  magist3r::cli::AddVggtOmegaCommand(app);
  magist3r::cli::AddMagmaCommand(app);
  magist3r::cli::AddParityCommand(app);
  magist3r::cli::AddFrontendBenchCommand(app);
#ifndef MAGIST3R_NETWORKS_ONLY
  magist3r::cli::AddTrainMagmaCommand(app);
  magist3r::cli::AddVocabularyCommand(app);
  magist3r::cli::AddEvalCommand(app);
  magist3r::cli::AddSimulateCommand(app);
  magist3r::cli::AddRunCommand(app);
  magist3r::cli::AddDemoCommand(app);
  magist3r::cli::AddServerCommand(app);
  magist3r::cli::AddAgentCommand(app);
  magist3r::cli::AddViewCommand(app);
  magist3r::cli::AddStatusCommand(app);
#endif
  // An unknown command is named (CLI11 would say "A subcommand is required",
  // or print the main help and exit 0 for `bogus --help`).
  if (argc > 1 && argv[1][0] != '-') {
    bool known = false;
    std::string names;
    for (const CLI::App* sub : app.get_subcommands([](const CLI::App*) { return true; })) {
      known = known || sub->get_name() == argv[1];
      names += (names.empty() ? "" : ", ") + sub->get_name();
    }
    if (!known) {
      std::fprintf(stderr, "magist3r: error: unknown command '%s' (commands: %s; magist3r --help lists them)\n",
                   argv[1], names.c_str());
      return 1;
    }
  }
  // Every failure ends in one line that names the command; nothing escapes
  // as an abort or a library's stack trace.
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  } catch (const magist3r::Error& e) {
    std::fprintf(stderr, "%s: error: %s\n", CommandName(app).c_str(), e.what());
    return 1;
  } catch (const std::bad_alloc&) {
    std::fprintf(stderr,
                 "%s: error: out of memory (arguments: %s); an input is larger than this machine can "
                 "hold\n",
                 CommandName(app).c_str(), Arguments(argc, argv).c_str());
    return 1;
  } catch (const std::exception& e) {
    std::string what = e.what();
    const std::size_t nl = what.find('\n');  // LibTorch appends a stack trace
    if (nl != std::string::npos) what.resize(nl);
    std::fprintf(stderr, "%s: error: %s (arguments: %s)\n", CommandName(app).c_str(), what.c_str(),
                 Arguments(argc, argv).c_str());
    return 1;
  } catch (...) {
    std::fprintf(stderr, "%s: error: unknown failure (arguments: %s)\n", CommandName(app).c_str(),
                 Arguments(argc, argv).c_str());
    return 1;
  }
  return 0;
}
