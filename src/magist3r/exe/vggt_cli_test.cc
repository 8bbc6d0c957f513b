// `magist3r vggt` on the dev parity vectors: the command's outputs against the
// reference outputs stored in the same file. (Built from nn/CMakeLists.txt
// with cmd_vggt.cc, without the rest of the binary.)
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "magist3r/exe/commands.h"
#include "magist3r/exe/network_cli_testing.h"
#include "magist3r/io/safetensors.h"
#include "magist3r/util/check.h"

namespace magist3r {
namespace {

using ::testing::HasSubstr;

// The parity vectors made by scripts/make_vggt_vectors.py (data/vggt/README.md).
const std::string kParity = std::string(MAGIST3R_SOURCE_DIR) + "/data/vggt/parity/";

void RunCli(std::vector<std::string> args) { cli_testing::RunCli(cli::AddVggtCommand, std::move(args)); }

TEST(VggtCli, WritesTheReferenceLayout) {
  const std::string out = ::testing::TempDir() + "/vggt_cli_out.safetensors";
  RunCli({"vggt", "--weights", kParity + "dev.safetensors", "--config", kParity + "dev.json", "--input",
          kParity + "dev.safetensors", "--output", out});
  auto got = SafetensorsFile::Open(out);
  auto want = SafetensorsFile::Open(kParity + "dev.safetensors");
  const int compared = cli_testing::ExpectOutputsMatch(*got, *want, {"case0", "case1"}, {"pose_enc", "depth", "depth_conf", "world_points", "world_points_conf",
                                  "extrinsic", "intrinsic"});
  EXPECT_EQ(compared, 14);
  EXPECT_EQ(got->size(), 14u);
  std::filesystem::remove(out);
}

TEST(VggtCli, MissingAndWrongWeightsAreClearErrors) {
  const std::string out = ::testing::TempDir() + "/vggt_cli_err.safetensors";
  try {
    RunCli({"vggt", "--weights", "/nonexistent/model.safetensors", "--input", kParity + "dev.safetensors",
            "--output", out});
    FAIL();
  } catch (const Error& e) {
    EXPECT_THAT(e.what(), HasSubstr("not found: /nonexistent/model.safetensors"));
    EXPECT_THAT(e.what(), HasSubstr("facebook/VGGT-1B"));
    EXPECT_THAT(e.what(), HasSubstr("convert_vggt_checkpoint.py"));
  }
  try {  // dev weights with the default (released 1B) configuration
    RunCli({"vggt", "--weights", kParity + "dev.safetensors", "--input", kParity + "dev.safetensors",
            "--output", out});
    FAIL();
  } catch (const Error& e) {
    EXPECT_THAT(e.what(), HasSubstr("do not match the model configuration"));
    EXPECT_THAT(e.what(), HasSubstr("aggregator.camera_token: file [1, 2, 1, 32], model [1, 2, 1, 1024]"));
  }
  EXPECT_FALSE(std::filesystem::exists(out));
}

}  // namespace
}  // namespace magist3r
