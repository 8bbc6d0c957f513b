// `magist3r magma` on the dev parity vectors: the command's outputs against the
// reference outputs stored in the same file, and its errors for bad input.
// (Built from nn/CMakeLists.txt with cmd_magma.cc, without the rest of the binary.)
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <limits>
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

const std::string kParity = std::string(MAGIST3R_SOURCE_DIR) + "/data/magma/parity/";

void RunCli(std::vector<std::string> args) { cli_testing::RunCli(cli::AddMagmaCommand, std::move(args)); }

std::string ErrorOf(std::vector<std::string> args) { return cli_testing::ErrorOf(cli::AddMagmaCommand, std::move(args)); }

std::vector<std::string> Command(const std::string& input, const std::string& output) {
  return {"magma", "--weights", kParity + "dev.safetensors", "--config", kParity + "dev.json", "--input", input,
          "--output", output};
}

TEST(MagmaCli, WritesTheReferenceLayout) {
  const std::string out = ::testing::TempDir() + "/magma_cli_out.safetensors";
  RunCli(Command(kParity + "dev.safetensors", out));
  auto got = SafetensorsFile::Open(out);
  auto want = SafetensorsFile::Open(kParity + "dev.safetensors");
  const int compared = cli_testing::ExpectOutputsMatch(*got, *want, {"case0", "case1"}, {"pts3d", "conf", "pose_enc"});
  EXPECT_EQ(compared, 6);
  EXPECT_EQ(got->size(), 6u);
  std::filesystem::remove(out);
}

TEST(MagmaCli, BadInputNamesTheFileAndTensor) {
  const std::string dir = ::testing::TempDir();
  const std::string out = dir + "/magma_cli_bad_out.safetensors";
  auto dev = SafetensorsFile::Open(kParity + "dev.safetensors");
  // case1 copied with one change per variant.
  auto write = [&](const std::string& path, const std::string& skip, const std::string& reshape, bool nan) {
    SafetensorsWriter w;
    for (const auto& [name, view] : dev->tensors()) {
      if (name.rfind("in.case1.", 0) != 0 || name == skip) continue;
      std::vector<float> data = view.ToFloat();
      std::vector<std::int64_t> shape = view.shape;
      if (name == reshape) {
        shape.back() -= 1;
        data.resize(data.size() / view.shape.back() * shape.back());
      }
      if (nan && name == "in.case1.pose_tokens") data[5] = std::numeric_limits<float>::quiet_NaN();
      w.AddF32(name, shape, data);
    }
    w.Write(path);
    return path;
  };
  const std::string missing = write(dir + "/magma_missing.safetensors", "in.case1.salad_tokens", "", false);
  EXPECT_THAT(ErrorOf(Command(missing, out)), AllOf(HasSubstr(missing), HasSubstr("no tensor 'in.case1.salad_tokens'")));
  const std::string narrow = write(dir + "/magma_narrow.safetensors", "", "in.case1.vggt_tokens", false);
  EXPECT_THAT(ErrorOf(Command(narrow, out)),
              AllOf(HasSubstr(narrow), HasSubstr("'in.case1.vggt_tokens' must be [R + S, grid^2, vggt_dim] = "
                                                 "[2, 16, 40], got [2, 16, 39]")));
  const std::string nan = write(dir + "/magma_nan.safetensors", "", "", true);
  EXPECT_THAT(ErrorOf(Command(nan, out)), AllOf(HasSubstr("'in.case1.pose_tokens' value 5 is not finite")));
  const std::string no_src = write(dir + "/magma_nosrc.safetensors", "in.case1.src_pts", "", false);
  EXPECT_THAT(ErrorOf(Command(no_src, out)), HasSubstr("no tensor 'in.case1.src_pts'"));
  SafetensorsWriter none;
  none.AddF32("images", {1}, std::vector<float>{0.5f});
  const std::string empty = dir + "/magma_none.safetensors";
  none.Write(empty);
  EXPECT_THAT(ErrorOf(Command(empty, out)), AllOf(HasSubstr(empty), HasSubstr("no 'in.<case>.ref_pts' tensors")));
  EXPECT_THAT(ErrorOf({"magma", "--weights", dir + "/nope.safetensors", "--input", kParity + "dev.safetensors",
                       "--output", out}),
              AllOf(HasSubstr("MAGMA weights file not found"), HasSubstr("convert_magma_checkpoint.py")));
  EXPECT_THAT(ErrorOf({"magma-bench", "--refs", "0"}), HasSubstr("--refs must be in [1, 64]"));
  EXPECT_FALSE(std::filesystem::exists(out));
}

}  // namespace
}  // namespace magist3r
