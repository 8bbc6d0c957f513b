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
#include "magist3r/io/safetensors.h"
#include "magist3r/util/check.h"

namespace magist3r {
namespace {

using ::testing::AllOf;
using ::testing::HasSubstr;

const std::string kParity = std::string(MAGIST3R_SOURCE_DIR) + "/data/salad/parity/";

void RunCli(std::vector<std::string> args) {
  CLI::App app{"test"};
  app.require_subcommand(1);
  cli::AddSaladCommand(app);
  std::reverse(args.begin(), args.end());  // CLI11 takes the arguments reversed
  app.parse(args);
}

std::string ErrorOf(std::vector<std::string> args) {
  try {
    RunCli(std::move(args));
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

TEST(SaladCli, WritesTheReferenceLayout) {
  const std::string out = ::testing::TempDir() + "/salad_cli_out.safetensors";
  RunCli({"salad", "--weights", kParity + "dev.safetensors", "--config", kParity + "dev.json", "--input",
          kParity + "dev.safetensors", "--output", out, "--batch", "1"});
  auto got = SafetensorsFile::Open(out);
  auto want = SafetensorsFile::Open(kParity + "dev.safetensors");
  int compared = 0;
  for (const std::string c : {"case0", "case1"}) {
    for (const std::string key : {"descriptor", "patch_tokens"}) {
      const std::string name = "out." + c + "." + key;
      const TensorView& w = want->Get(name);
      const TensorView& g = got->Get(name, w.shape);
      const auto gv = g.ToFloat(), wv = w.ToFloat();
      double err = 0, scale = 0;
      for (std::size_t i = 0; i < wv.size(); ++i) {
        err = std::max(err, std::abs(static_cast<double>(gv[i]) - wv[i]));
        scale = std::max(scale, std::abs(static_cast<double>(wv[i])));
      }
      EXPECT_LT(err / scale, 1e-4) << name;
      ++compared;
    }
  }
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
