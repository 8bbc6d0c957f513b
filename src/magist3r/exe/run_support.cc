#include "magist3r/exe/run_support.h"

#include <signal.h>

#include <cstdio>
#include <filesystem>
#include <fstream>

#include "magist3r/eval/evaluate_run.h"
#include "magist3r/eval/report.h"
#include "magist3r/io/file_utils.h"
#include "magist3r/util/check.h"
#include "magist3r/util/strings.h"

namespace magist3r::cli {

SimulatedSourceOptions SimulatedOptionsFromFlags(const std::string& preset, int width, std::uint64_t seed,
                                                 const std::vector<std::string>& sets) {
  SimulatedSourceOptions sim = SimulatedSourceOptions::Preset(preset, "--sim-preset");
  sim.width = width;
  sim.seed = seed;
  for (const std::string& kv : sets) {
    const std::size_t eq = kv.find('=');
    MAGIST3R_REQUIRE(eq != std::string::npos && eq > 0, "--sim: expected KEY=VALUE, got '", kv, "'");
    sim.Set(Trim(kv.substr(0, eq)), kv.substr(eq + 1), "--sim " + kv);
  }
  return sim;
}

void EvaluateRunFolder(const Dataset& dataset, const std::string& out, const std::vector<std::string>& run_agents) {
  EvalOptions eval;
  for (const std::string& a : run_agents)
    if (dataset.Agent(a).HasGroundTruth()) eval.agents.push_back(a);
  if (eval.agents.empty()) return;
  const EvalResult metrics = EvaluateRun(dataset, out, eval);
  WriteEvalReports(metrics, out);
  std::printf("%s%s\n  report: %s/report.html\n", MetricsMarkdown(metrics).c_str(),
              CoverageSummaryLine(metrics).c_str(), out.c_str());
}

std::string ReadOptionFile(const std::string& path, const std::string& option, bool trim) {
  std::vector<std::uint8_t> bytes;
  try {
    bytes = ReadFileBytes(path);
  } catch (const Error& e) {
    ThrowError(option, " ", path, ": ", e.what());
  }
  MAGIST3R_REQUIRE(bytes.size() <= (1u << 20), option, " ", path, ": larger than 1 MiB, not a token or certificate");
  std::string text(bytes.begin(), bytes.end());
  if (trim) text = Trim(text);
  MAGIST3R_REQUIRE(!text.empty(), option, " ", path, ": the file is empty");
  return text;
}

void WriteOptionFile(const std::string& path, const std::string& text, const std::string& option) {
  const std::string tmp = path + ".tmp";
  {
    std::ofstream f(tmp, std::ios::binary | std::ios::trunc);
    MAGIST3R_REQUIRE(f.good(), option, " ", path, ": cannot write");
    f << text;
    MAGIST3R_REQUIRE(f.good(), option, " ", path, ": writing failed");
  }
  std::error_code ec;
  std::filesystem::rename(tmp, path, ec);
  MAGIST3R_REQUIRE(!ec, option, " ", path, ": cannot write (", ec.message(), ")");
}

void WritePortFile(const std::string& path, int port, const std::string& option) {
  WriteOptionFile(path, std::to_string(port) + "\n", option);
}

namespace {
std::atomic<bool> g_stop_requested{false};
void OnStopSignal(int) { g_stop_requested = true; }
}  // namespace

const std::atomic<bool>& StopRequested() {
  static const bool installed = [] {
    struct sigaction sa {};
    sa.sa_handler = OnStopSignal;
    sigaction(SIGINT, &sa, nullptr);
    sigaction(SIGTERM, &sa, nullptr);
    return true;
  }();
  (void)installed;
  return g_stop_requested;
}

}  // namespace magist3r::cli
