// `magist3r salad` on the dev parity vectors: the command's outputs against the
// reference outputs stored in the same file, and its errors for bad input.
// (Built from nn/CMakeLists.txt with cmd_salad.cc, without the rest of the binary.)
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

using ::testing::AllOf;
using ::testing::HasSubstr;

const std::string kParity = std::string(MAGIST3R_SOURCE_DIR) + "/data/salad/parity/";

void RunCli(std::vector<std::string> args) { cli_testing::RunCli(cli::AddSaladCommand, std::move(args)); }

std::string ErrorOf(std::vector<std::string> args) { return cli_testing::ErrorOf(cli::AddSaladCommand, std::move(args)); }

TEST(SaladCli, WritesTheReferenceLayout) {
  const std::string out = ::testing::TempDir() + "/salad_cli_out.safetensors";
  RunCli({"salad", "--weights", kParity + "dev.safetensors", "--config", kParity + "dev.json", "--input",
          kParity + "dev.safetensors", "--output", out, "--batch", "1"});
  auto got = SafetensorsFile::Open(out);
  auto want = SafetensorsFile::Open(kParity + "dev.safetensors");
  const int compared = cli_testing::ExpectOutputsMatch(*got, *want, {"case0", "case1"}, {"descriptor", "patch_tokens"});
  EXPECT_EQ(compared, 4);
  EXPECT_EQ(got->size(), 4u);
  std::filesystem::remove(out);
}

TEST(SaladCli, BadInputNamesTheFileAndTensor) {
  const std::string dir = ::testing::TempDir();
  const std::string out = dir + "/salad_cli_bad_out.safetensors";
  // Values outside [0, 1] (an image in 0..255 by mistake).
  SafetensorsWriter w;
  w.AddF32("in.x.images", {1, 3, 28, 28}, std::vector<float>(3 * 28 * 28, 200.0f));
  const std::string bytes = dir + "/salad_cli_255.safetensors";
  w.Write(bytes);
  EXPECT_THAT(ErrorOf({"salad", "--weights", kParity + "dev.safetensors", "--config", kParity + "dev.json",
                       "--input", bytes, "--output", out}),
              AllOf(HasSubstr(bytes), HasSubstr("'in.x.images'"), HasSubstr("must be in [0, 1]")));
  // Not [N, 3, H, W].
  SafetensorsWriter g;
  g.AddF32("in.x.images", {1, 1, 28, 28}, std::vector<float>(28 * 28, 0.5f));
  const std::string gray = dir + "/salad_cli_gray.safetensors";
  g.Write(gray);
  EXPECT_THAT(ErrorOf({"salad", "--weights", kParity + "dev.safetensors", "--config", kParity + "dev.json",
                       "--input", gray, "--output", out}),
              AllOf(HasSubstr(gray), HasSubstr("must be [N, 3, H, W]"), HasSubstr("[1, 1, 28, 28]")));
  // No images at all.
  SafetensorsWriter none;
  none.AddF32("images", {1, 3, 28, 28}, std::vector<float>(3 * 28 * 28, 0.5f));
  const std::string empty = dir + "/salad_cli_none.safetensors";
  none.Write(empty);
  EXPECT_THAT(ErrorOf({"salad", "--weights", kParity + "dev.safetensors", "--config", kParity + "dev.json",
                       "--input", empty, "--output", out}),
              AllOf(HasSubstr(empty), HasSubstr("no 'in.<case>.images' tensors")));
  EXPECT_THAT(ErrorOf({"salad-bench", "--images", "0"}), HasSubstr("--images must be in [1, 1024]"));
  EXPECT_FALSE(std::filesystem::exists(out));
}

}  // namespace
}  // namespace magist3r
