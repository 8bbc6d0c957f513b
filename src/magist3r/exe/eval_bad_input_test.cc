// `magist3r eval` on malformed inputs: one row per class, on a run of a tiny
// generated scene; checks the exit code, that the message names the input,
// and that nothing but the evaluation's own files changed.
#include <sys/stat.h>

#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "magist3r/exe/cli_test_util.h"

namespace fs = std::filesystem;

namespace magist3r::clitest {
namespace {

struct Row {
  std::string name;
  std::function<void(const fs::path& root)> setup;  // ROOT/scene, ROOT/run
  std::vector<std::string> args;                    // "GT" and "EST" are replaced
  int code;
  std::vector<std::string> expect;
};

const std::vector<Row>& Rows() {
  static const std::vector<Row> rows = {
      {"a good evaluation", nullptr, {}, 0, {"ATE"}},
      {"est is a file", nullptr, {"--est", "EST/run.json"}, 1, {"--est", "is a file"}},
      {"est is missing", nullptr, {"--est", "EST/nothing"}, 1, {"--est", "not found"}},
      {"rpe-delta beyond the trajectory", nullptr, {"--rpe-delta", "5000"}, 1,
       {"--rpe-delta 5000", "associated poses"}},
      {"max-dt 0", nullptr, {"--max-dt", "0"}, 1, {"--max-dt"}},
      {"gt-voxel 0", nullptr, {"--gt-voxel", "0"}, 1, {"--gt-voxel"}},
      {"threads 100000", nullptr, {"--threads", "100000"}, 1, {"--threads", "[0, 1024]"}},
      {"PLY header promises fewer vertices", [](const fs::path& root) {
         const std::string p = (root / "run/global.ply").string();
         std::string t = ReadFile(p);
         const std::size_t at = t.find("element vertex ");
         const std::size_t end = t.find('\n', at);
         const long long n = std::stoll(t.substr(at + 15, end - at - 15));
         t.replace(at, end - at, "element vertex " + std::to_string(n / 2));
         WriteFile(p, t);
       }, {}, 1, {"global.ply", "declares"}},
      {"PLY vertex count 10^15", [](const fs::path& root) {
         const std::string p = (root / "run/global.ply").string();
         std::string t = ReadFile(p);
         const std::size_t at = t.find("element vertex ");
         const std::size_t end = t.find('\n', at);
         t.replace(at, end - at, "element vertex 1000000000000000");
         WriteFile(p, t);
       }, {}, 1, {"global.ply", "1000000000000000"}},
      // An unreadable trajectory is not an error of the evaluation: the agent is
      // scored as uncovered, with a warning naming the file and the cause.
      {"trajectory is a FIFO", [](const fs::path& root) {
         fs::remove(root / "run/agent_0.tum");
         ASSERT_EQ(::mkfifo((root / "run/agent_0.tum").c_str(), 0600), 0);
       }, {}, 0, {"agent_0.tum", "not a regular file", "coverage 0"}},
      {"trajectory line with 7 values", [](const fs::path& root) {
         WriteFile((root / "run/agent_0.tum").string(), "0 1 2 3 0 0 0\n");
       }, {}, 0, {"agent_0.tum:1", "expected 8 values", "coverage 0"}},
      {"GT agent results is a file", [](const fs::path& root) {
         fs::remove_all(root / "scene/agent_1/results");
         WriteFile((root / "scene/agent_1/results").string(), "x");
       }, {"--no-recon"}, 1, {"agent_1", "--skip-bad-agents"}},
      {"corrupt GT depth is skipped", [](const fs::path& root) {
         const fs::path d = root / "scene/agent_0/results/depth000000.png";
         fs::resize_file(d, fs::file_size(d) / 2);
         fs::remove(root / "scene/gt_points.ply");
       }, {}, 0, {"depth map(s) could not be read", "ATE"}},
  };
  return rows;
}

class EvalBadInput : public ::testing::TestWithParam<std::size_t> {};

TEST_P(EvalBadInput, ExitCodeMessageAndNothingElseTouched) {
  const Row& row = Rows()[GetParam()];
  Scratch root("eval_" + std::to_string(GetParam()));
  fs::copy(SharedRunOfTinyScene() / "scene", root.path() / "scene", fs::copy_options::recursive);
  fs::copy(SharedRunOfTinyScene() / "run", root.path() / "run", fs::copy_options::recursive);
  if (row.setup) row.setup(root.path());
  const Snapshot before = TakeSnapshot(root.path());
  std::vector<std::string> args = {"eval"};
  bool has_est = false;
  for (const std::string& a : row.args) has_est = has_est || a == "--est";
  args.push_back("--gt");
  args.push_back((root.path() / "scene").string());
  if (!has_est) {
    args.push_back("--est");
    args.push_back((root.path() / "run").string());
  }
  for (std::string a : row.args) {
    const std::size_t at = a.find("EST");
    if (at != std::string::npos) a.replace(at, 3, (root.path() / "run").string());
    args.push_back(a);
  }
  const CliResult r = RunMagist3r(args, 90);
  EXPECT_EQ(r.code, row.code) << row.name << "\n" << r.output;
  for (const std::string& want : row.expect)
    EXPECT_NE(r.output.find(want), std::string::npos) << row.name << ": no '" << want << "' in\n" << r.output;
  for (const std::string& c : Changed(before, TakeSnapshot(root.path()))) {
    const std::string path = c.substr(c.find(' ') + 1);
    const bool own = path == "run/metrics.json" || path == "run/metrics.md" || path == "run/report.html";
    EXPECT_TRUE(own && row.code == 0) << row.name << ": " << c;
  }
}

INSTANTIATE_TEST_SUITE_P(Rows, EvalBadInput, ::testing::Range<std::size_t>(0, Rows().size()));

}  // namespace
}  // namespace magist3r::clitest
