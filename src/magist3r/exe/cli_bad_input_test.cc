// The command line as a whole, and the commands without a table of their
// own (simulate, vggt, vggt-bench), on malformed input: exit code, a message
// that names the input, no crash or hang, nothing touched.
#include <sys/stat.h>

#include <filesystem>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "magist3r/exe/cli_test_util.h"

namespace fs = std::filesystem;

namespace magist3r::clitest {
namespace {

struct Row {
  std::string name;
  std::vector<std::string> args;  // "TMP" is replaced by the case folder
  int code;
  std::vector<std::string> expect;
  bool needs_vggt = false;
};

const std::vector<Row>& Rows() {
  static const std::vector<Row> rows = {
      {"unknown command", {"bogus"}, 1, {"unknown command 'bogus'", "run"}},
      {"unknown command with --help", {"bogus", "--help"}, 1, {"unknown command 'bogus'"}},
      {"no command", {}, -1, {"subcommand"}},
      {"unknown option", {"info", "--bogus"}, -1, {"--bogus"}},
      {"simulate into a non-empty folder", {"simulate", "--out", "TMP/full", "--frames", "2"}, 1,
       {"TMP/full", "refusing"}},
      {"simulate width 100000", {"simulate", "--out", "TMP/new", "--width", "100000"}, 1, {"width", "100000"}},
      {"vggt-bench threads 100000", {"vggt-bench", "--threads", "100000"}, 1, {"--threads", "[0, 1024]"}, true},
      {"vggt-bench width 100000", {"vggt-bench", "--width", "100000"}, 1, {"--width", "[1, 8192]"}, true},
      {"vggt config depth 4.5", {"vggt-bench", "--config", "TMP/depth.json"}, 1, {"depth.json", "'depth'", "4.5"}, true},
      {"vggt config embed_dim 10^12", {"vggt-bench", "--config", "TMP/huge.json"}, 1, {"huge.json", "embed_dim"}, true},
      {"vggt weights a FIFO", {"vggt", "--weights", "TMP/fifo", "--input", "TMP/fifo", "--output", "TMP/o"}, 1,
       {"TMP/fifo", "not a regular file"}, true},
      {"train-magma without data", {"train-magma", "--out", "TMP/new", "--vggt-omega-weights", "w", "--salad-weights",
       "s"}, 1, {"no training data", "--data", "--generate"}, true},
      {"train-magma lr 0", {"train-magma", "--out", "TMP/new", "--vggt-omega-weights", "w", "--salad-weights", "s",
       "--generate", "1", "--lr", "0"}, 1, {"--lr must be in (0, 1)"}, true},
      {"train-magma rank outside the world", {"train-magma", "--out", "TMP/new", "--vggt-omega-weights", "w",
       "--salad-weights", "s", "--generate", "1", "--world-size", "2", "--rank", "2"}, 1,
       {"--rank must be in [0, --world-size 2), got 2"}, true},
      {"train-magma into a folder that holds a run", {"train-magma", "--out", "TMP/run", "--vggt-omega-weights", "w",
       "--salad-weights", "s", "--generate", "1"}, 1, {"TMP/run already holds a training run", "--resume"}, true},
      {"train-magma resume without a checkpoint", {"train-magma", "--out", "TMP/full", "--vggt-omega-weights", "w",
       "--salad-weights", "s", "--generate", "1", "--resume"}, 1, {"--resume: no checkpoint in TMP/full"}, true},
      {"train-magma unknown regime", {"train-magma", "--out", "TMP/new", "--vggt-omega-weights", "w",
       "--salad-weights", "s", "--generate", "1", "--regime", "bogus"}, 1, {"--regime: unknown regime 'bogus'"}, true},
      {"train-magma negative backbone blocks", {"train-magma", "--out", "TMP/new", "--vggt-omega-weights", "w",
       "--salad-weights", "s", "--generate", "1", "--train-salad-blocks", "-1"}, 1,
       {"--train-vggt-omega-blocks and --train-salad-blocks must be >= 0, got 0 and -1"}, true},
      {"magma-eval unknown regime", {"magma-eval", "--vggt-omega-weights", "w", "--salad-weights", "s",
       "--generate", "1", "--out", "TMP/new", "--regime", "bogus"}, 1, {"--regime: unknown regime 'bogus'"}, true},
      {"magma-eval config missing", {"magma-eval", "--config", "TMP/none.json", "--vggt-omega-weights", "w",
       "--salad-weights", "s", "--data", "TMP/full"}, 1, {"none.json"}, true},
      {"vggt input /dev/zero", {"vggt", "--weights", "/dev/zero", "--input", "/dev/zero", "--output", "TMP/o"}, 1,
       {"/dev/zero", "not a regular file"}, true},
  };
  return rows;
}

bool HasVggt() {
#ifdef MAGIST3R_HAVE_VGGT
  return true;
#else
  return false;
#endif
}

class CliBadInput : public ::testing::TestWithParam<std::size_t> {};

TEST_P(CliBadInput, ExitCodeMessageAndNothingTouched) {
  const Row& row = Rows()[GetParam()];
  if (row.needs_vggt && !HasVggt()) GTEST_SKIP() << "this build has no vggt";
  Scratch tmp("cli_" + std::to_string(GetParam()));
  fs::create_directories(tmp.path() / "full");
  WriteFile(tmp / "full/mine.txt", "x");
  fs::create_directories(tmp.path() / "run");
  WriteFile(tmp / "run/checkpoint.safetensors", "x");
  WriteFile(tmp / "depth.json", R"({"depth": 4.5})");
  WriteFile(tmp / "huge.json", R"({"embed_dim": 1000000000000})");
  ASSERT_EQ(::mkfifo((tmp.path() / "fifo").c_str(), 0600), 0);
  const Snapshot before = TakeSnapshot(tmp.path());
  std::vector<std::string> args;
  for (std::string a : row.args) {
    const std::size_t at = a.find("TMP");
    if (at != std::string::npos) a.replace(at, 3, tmp.path().string());
    args.push_back(a);
  }
  const CliResult r = RunMagist3r(args, 60);
  if (row.code == -1) EXPECT_NE(r.code, 0) << row.name << "\n" << r.output;  // CLI11's own codes
  else EXPECT_EQ(r.code, row.code) << row.name << "\n" << r.output;
  for (std::string want : row.expect) {
    const std::size_t at = want.find("TMP");
    if (at != std::string::npos) want.replace(at, 3, tmp.path().string());
    EXPECT_NE(r.output.find(want), std::string::npos) << row.name << ": no '" << want << "' in\n" << r.output;
  }
  EXPECT_EQ(r.output.find("terminate called"), std::string::npos) << r.output;
  EXPECT_TRUE(Changed(before, TakeSnapshot(tmp.path())).empty()) << row.name;
}

INSTANTIATE_TEST_SUITE_P(Rows, CliBadInput, ::testing::Range<std::size_t>(0, Rows().size()));

}  // namespace
}  // namespace magist3r::clitest
