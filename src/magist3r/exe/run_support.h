// What `magist3r run`, `magist3r server` and `magist3r agent` share: the
// simulated source's options from its flags, and the evaluation of a run
// folder against the dataset's ground truth.
#pragma once

#include <atomic>
#include <string>
#include <vector>

#include "magist3r/frontend/simulated_source.h"
#include "magist3r/io/dataset.h"

namespace magist3r::cli {

// The preset (--sim-preset) first, then --width, --seed and every --sim
// KEY=VALUE on top. Throws naming the option that is wrong.
SimulatedSourceOptions SimulatedOptionsFromFlags(const std::string& preset, int width, std::uint64_t seed,
                                                 const std::vector<std::string>& sets);

// With ground truth for any of `run_agents`: metrics.json, the Markdown and
// the HTML report in `out`, and the summary on stdout. Every agent of the run
// is scored; one outside the world frame counts as uncovered.
void EvaluateRunFolder(const Dataset& dataset, const std::string& out, const std::vector<std::string>& run_agents);

// A secret or certificate file of a network option (--token-file, --tls-*):
// its contents, surrounding white space trimmed when `trim`. Throws naming the
// option when it is missing, unreadable, empty or larger than 1 MiB.
std::string ReadOptionFile(const std::string& path, const std::string& option, bool trim);

// Writes `text` to `path` (through PATH.tmp and a rename, so a reader never
// sees half a file); throws naming `option` when it cannot.
void WriteOptionFile(const std::string& path, const std::string& text, const std::string& option);
// A --port-file: the port and a newline.
void WritePortFile(const std::string& path, int port, const std::string& option);

// Set once SIGINT or SIGTERM arrived (the handlers are installed on the
// first call): long-running commands poll it and stop cleanly.
const std::atomic<bool>& StopRequested();

}  // namespace magist3r::cli
