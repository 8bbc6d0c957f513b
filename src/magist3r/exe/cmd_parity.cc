// `magist3r parity`: a port against the reference's outputs on a device (the
// GPU check of scripts/device_check.sh; the tests check the shipped vectors on
// the CPU): runs the network of a parity-vector file and compares every
// output it holds.
#include <cstdio>
#include <fstream>
#include <memory>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "magist3r/exe/commands.h"
#include "magist3r/util/check.h"
#include "magist3r/util/timer.h"

#ifdef MAGIST3R_HAVE_VGGT
#include "magist3r/io/safetensors.h"
#include "magist3r/nn/device_stats.h"
#include "magist3r/nn/parity.h"
#endif

namespace magist3r::cli {

#ifdef MAGIST3R_HAVE_VGGT
namespace {

struct ParityArgs {
  ParityCheckOptions check;
  double tolerance = 1e-4;
  std::string json;
};

void RunParity(const ParityArgs& args) {
  MAGIST3R_REQUIRE(args.tolerance > 0 && args.tolerance <= 1, "--tolerance must be in (0, 1], got ", args.tolerance);
  Timer timer;
  const std::vector<ParityRow> rows = RunParityCheck(args.check);
  const double seconds = timer.Seconds();
  double worst = 0;
  std::string worst_name;
  nlohmann::json out_rows = nlohmann::json::array();
  for (const ParityRow& r : rows) {
    std::printf("  %-6s %-28s %-18s max rel err %.3g%s\n", r.case_name.c_str(), r.output.c_str(),
                ShapeToString(r.shape).c_str(), r.max_rel_error, r.max_rel_error < args.tolerance ? "" : "  OVER");
    if (r.max_rel_error >= worst) {
      worst = r.max_rel_error;
      worst_name = r.case_name + "." + r.output;
    }
    out_rows.push_back({{"case", r.case_name}, {"output", r.output}, {"shape", r.shape},
                        {"max_rel_error", r.max_rel_error}});
  }
  const bool pass = worst < args.tolerance;
  std::printf("parity %s on %s%s: %zu outputs, worst %.3g (%s), tolerance %.3g: %s (%.2f s)\n",
              args.check.network.c_str(), args.check.device.c_str(), args.check.bf16 ? " (bf16)" : "", rows.size(),
              worst, worst_name.c_str(), args.tolerance, pass ? "PASS" : "FAIL", seconds);
  if (!args.json.empty()) {
    nlohmann::json j = {{"network", args.check.network},
                        {"vectors", args.check.vectors},
                        {"device", args.check.device},
                        {"torch", TorchBuildDescription(args.check.device)},
                        {"autocast", args.check.bf16 ? "bf16" : "none"},
                        {"tolerance", args.tolerance},
                        {"worst", worst},
                        {"worst_output", worst_name},
                        {"pass", pass},
                        {"rows", out_rows}};
    std::ofstream f(args.json);
    f << j.dump(2) << "\n";
    MAGIST3R_REQUIRE(f.good(), "--json: cannot write ", args.json);
  }
  MAGIST3R_REQUIRE(pass, "parity of ", args.check.network, " on ", args.check.device, ": ", worst_name,
                   " differs from the reference by ", worst, " (relative), above --tolerance ", args.tolerance);
}

}  // namespace

void AddParityCommand(CLI::App& app) {
  auto args = std::make_shared<ParityArgs>();
  auto* cmd = app.add_subcommand(
      "parity", "Run the network of a parity-vector file (scripts/make_*_vectors.py) on a device and compare every "
                "output with the reference's (max |ours - ref| / max |ref|)");
  cmd->add_option("--network", args->check.network, "vggt, vggt-omega, salad or magma")->required();
  cmd->add_option("--vectors", args->check.vectors, "Vectors (safetensors: w.*, in.<case>.*, out.<case>.*)")
      ->required();
  cmd->add_option("--config", args->check.config, "The vectors' model configuration (JSON)")->required();
  cmd->add_option("--device", args->check.device, "Torch device: cpu, cuda, cuda:N")->capture_default_str();
  cmd->add_option("--threads", args->check.num_threads, "Torch intra-op threads (0 = default)")
      ->capture_default_str();
  cmd->add_flag("--bf16", args->check.bf16,
                "Our forward under bf16 autocast, for vectors the reference wrote under autocast");
  cmd->add_option("--tolerance", args->tolerance, "Largest relative error that passes")->capture_default_str();
  cmd->add_option("--json", args->json, "Also write the rows as JSON");
  cmd->callback([args] { RunParity(*args); });
}
#else
void AddParityCommand(CLI::App& app) {
  auto* cmd = app.add_subcommand("parity", "Parity against the reference (not available: built without LibTorch)");
  cmd->allow_extras();
  cmd->callback([] { ThrowError("magist3r parity: this binary was built without LibTorch (MAGIST3R_WITH_TORCH=OFF)"); });
}
#endif

}  // namespace magist3r::cli
