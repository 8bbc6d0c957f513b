// The commands of the GPU check (scripts/device_check.sh), run here on the CPU:
// `magist3r parity` on the shipped vectors (and on a copy with one reference
// output changed, which it must catch), the `-bench --json` records, and
// `magist3r frontend-bench`. (Built from nn/CMakeLists.txt with the command
// sources it needs, without the rest of the binary.)
#include <cmath>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "magist3r/exe/commands.h"
#include "magist3r/exe/network_cli_testing.h"
#include "magist3r/io/safetensors.h"
#include "magist3r/nn/parity.h"

namespace magist3r {
namespace {

using ::testing::AllOf;
using ::testing::HasSubstr;

const std::string kData = std::string(MAGIST3R_SOURCE_DIR) + "/data/";

void AddAll(CLI::App& app) {
  cli::AddVggtCommand(app);
  cli::AddSaladCommand(app);
  cli::AddParityCommand(app);
  cli::AddFrontendBenchCommand(app);
}
void RunCli(std::vector<std::string> args) { cli_testing::RunCli(AddAll, std::move(args)); }
std::string ErrorOf(std::vector<std::string> args) { return cli_testing::ErrorOf(AddAll, std::move(args)); }

nlohmann::json ReadJson(const std::string& path) {
  std::ifstream in(path);
  EXPECT_TRUE(in.good()) << path;
  return nlohmann::json::parse(in);
}

struct Vectors {
  std::string network, vectors, config;
  std::size_t outputs;  // out.* tensors in the file
};
std::vector<Vectors> Shipped() {
  return {{"vggt", kData + "vggt/parity/dev.safetensors", kData + "vggt/parity/dev.json", 32},
          {"vggt-omega", kData + "vggt_omega/parity/dev.safetensors", kData + "vggt_omega/parity/dev.json", 22},
          {"salad", kData + "salad/parity/dev.safetensors", kData + "salad/parity/dev.json", 13},
          {"magma", kData + "magma/parity/dev.safetensors", kData + "magma/parity/dev.json", 6}};
}

TEST(Parity, EveryOutputOfTheShippedVectorsMatchesOnTheCpu) {
  for (const Vectors& v : Shipped()) {
    ParityCheckOptions o;
    o.network = v.network;
    o.vectors = v.vectors;
    o.config = v.config;
    const std::vector<ParityRow> rows = RunParityCheck(o);
    EXPECT_EQ(rows.size(), v.outputs) << v.network;
    for (const ParityRow& r : rows) EXPECT_LT(r.max_rel_error, 1e-4) << v.network << " " << r.case_name << "." << r.output;
  }
}

TEST(Parity, ADifferentReferenceOutputIsCaughtAndTheCommandFails) {
  // The MAGMA vectors with one reference output moved by 1 %.
  const Vectors v = Shipped()[3];
  auto file = SafetensorsFile::Open(v.vectors);
  SafetensorsWriter w;
  for (const std::string& name : file->Names()) {
    std::vector<float> values = file->Get(name).ToFloat();
    if (name == "out.case1.pose_enc") {
      for (float& x : values) x *= 1.01f;
    }
    w.AddF32(name, file->Get(name).shape, values);
  }
  const std::string changed = ::testing::TempDir() + "/parity_changed.safetensors";
  w.Write(changed);
  ParityCheckOptions o;
  o.network = "magma";
  o.vectors = changed;
  o.config = v.config;
  int over = 0;
  for (const ParityRow& r : RunParityCheck(o)) {
    if (r.case_name == "case1" && r.output == "pose_enc") {
      EXPECT_NEAR(r.max_rel_error, 0.0099, 0.001);
      ++over;
    } else {
      EXPECT_LT(r.max_rel_error, 1e-4) << r.case_name << "." << r.output;
    }
  }
  EXPECT_EQ(over, 1);
  const std::string json = ::testing::TempDir() + "/parity_changed.json";
  EXPECT_THAT(ErrorOf({"parity", "--network", "magma", "--vectors", changed, "--config", v.config, "--json", json}),
              AllOf(HasSubstr("case1.pose_enc"), HasSubstr("above --tolerance")));
  const nlohmann::json j = ReadJson(json);
  EXPECT_FALSE(j["pass"].get<bool>());
  EXPECT_EQ(j["worst_output"], "case1.pose_enc");
  EXPECT_EQ(j["rows"].size(), 6u);
  std::filesystem::remove(changed);
}

TEST(Parity, TheCommandPassesOnTheShippedVectorsAndWritesItsRows) {
  const Vectors v = Shipped()[2];
  const std::string json = ::testing::TempDir() + "/parity_salad.json";
  RunCli({"parity", "--network", "salad", "--vectors", v.vectors, "--config", v.config, "--json", json});
  const nlohmann::json j = ReadJson(json);
  EXPECT_TRUE(j["pass"].get<bool>());
  EXPECT_EQ(j["device"], "cpu");
  EXPECT_EQ(j["autocast"], "none");
  EXPECT_EQ(j["rows"].size(), 13u);
  EXPECT_LT(j["worst"].get<double>(), 1e-4);
  EXPECT_THAT(j["torch"].get<std::string>(), HasSubstr("LibTorch"));
}

TEST(Parity, BadInputIsNamed) {
  const Vectors salad = Shipped()[2], magma = Shipped()[3];
  EXPECT_THAT(ErrorOf({"parity", "--network", "dust3r", "--vectors", salad.vectors, "--config", salad.config}),
              HasSubstr("--network must be vggt, vggt-omega, salad or magma"));
  EXPECT_THAT(ErrorOf({"parity", "--network", "salad", "--vectors", "/nonexistent.safetensors", "--config",
                       salad.config}),
              AllOf(HasSubstr("--vectors"), HasSubstr("/nonexistent.safetensors")));
  EXPECT_THAT(ErrorOf({"parity", "--network", "salad", "--vectors", salad.vectors, "--config", salad.config,
                       "--tolerance", "0"}),
              HasSubstr("--tolerance must be in (0, 1]"));
  // The MAGMA vectors given as SALAD's: its weights do not fit.
  EXPECT_THAT(ErrorOf({"parity", "--network", "salad", "--vectors", magma.vectors, "--config", salad.config}),
              HasSubstr(magma.vectors));
  // A file without cases.
  SafetensorsWriter w;
  w.AddF32("w.x", {1}, std::vector<float>{1});
  const std::string none = ::testing::TempDir() + "/parity_none.safetensors";
  w.Write(none);
  EXPECT_THAT(ErrorOf({"parity", "--network", "magma", "--vectors", none, "--config", magma.config}),
              AllOf(HasSubstr(none), HasSubstr("no parity case")));
  EXPECT_THAT(ErrorOf({"vggt-bench", "--warmup", "-1"}), HasSubstr("--warmup must be in [0, 100]"));
}

TEST(BenchJson, TheBenchmarksWriteTheRecordTheDeviceCheckReads) {
  const std::string json = ::testing::TempDir() + "/bench_vggt.json";
  RunCli({"vggt-bench", "--config", kData + "vggt/parity/dev.json", "--frames", "2", "--height", "28", "--width",
          "42", "--warmup", "1", "--repeat", "2", "--json", json});
  const nlohmann::json j = ReadJson(json);
  EXPECT_EQ(j["impl"], "magist3r");
  EXPECT_EQ(j["network"], "vggt");
  EXPECT_EQ(j["device"], "cpu");
  EXPECT_EQ(j["autocast"], "none");  // bf16 only on CUDA
  EXPECT_EQ(j["warmup"], 1);
  EXPECT_EQ(j["times_s"].size(), 2u);
  EXPECT_GT(j["best_s"].get<double>(), 0);
  EXPECT_LE(j["best_s"].get<double>(), j["mean_s"].get<double>());
  EXPECT_EQ(j["inputs"]["frames"], 2);
  EXPECT_EQ(j["inputs"]["width"], 42);
  EXPECT_GT(j["parameters"].get<long long>(), 100000);
  EXPECT_GT(j["peak_rss_mib"].get<double>(), 10);
  EXPECT_TRUE(j["peak_gpu_mib"].is_null());  // no GPU counter on the CPU
}

TEST(FrontendBench, CountsTheInputFramesOfEveryAgent) {
  const std::string json = ::testing::TempDir() + "/frontend.json";
  RunCli({"frontend-bench", "--config", kData + "vggt_omega/parity/dev.json", "--salad-config",
          kData + "salad/parity/dev.json", "--agents", "3", "--window", "4", "--stride", "2", "--height", "32",
          "--width", "48", "--rounds", "2", "--json", json});
  const nlohmann::json j = ReadJson(json);
  EXPECT_EQ(j["network"], "frontend-vggt-omega");
  EXPECT_EQ(j["inputs"]["agents"], 3);
  EXPECT_EQ(j["times_s"].size(), 2u);
  double total = 0;
  for (double s : j["times_s"]) total += s;
  // 3 agents x 2 new frames per round, 2 rounds.
  // (the JSON holds the figure to 6 significant digits)
  EXPECT_NEAR(j["inputs"]["input_frames_per_s"].get<double>(), 12.0 / total, 1e-4 * 12.0 / total);
  // Every agent's window in one forward pass: the same count of frames.
  RunCli({"frontend-bench", "--config", kData + "vggt_omega/parity/dev.json", "--salad-config",
          kData + "salad/parity/dev.json", "--agents", "3", "--window", "4", "--stride", "2", "--height", "32",
          "--width", "48", "--rounds", "1", "--batch-agents", "--json", json});
  const nlohmann::json b = ReadJson(json);
  EXPECT_TRUE(b["inputs"]["batch_agents"].get<bool>());
  const double batched_fps = 6.0 / b["times_s"][0].get<double>();
  EXPECT_NEAR(b["inputs"]["input_frames_per_s"].get<double>(), batched_fps, 1e-4 * batched_fps);
  EXPECT_THAT(ErrorOf({"frontend-bench", "--model", "vggt", "--batch-agents"}),
              HasSubstr("--batch-agents: only for --model vggt-omega"));
  EXPECT_THAT(ErrorOf({"frontend-bench", "--stride", "11"}), HasSubstr("--stride must be in [1, --window = 10]"));
  EXPECT_THAT(ErrorOf({"frontend-bench", "--model", "dust3r"}), HasSubstr("--model must be vggt-omega or vggt"));
}

}  // namespace
}  // namespace magist3r
