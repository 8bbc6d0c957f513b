// `magist3r run` on malformed inputs: a tiny generated scene, corrupted in
// code, one row per input class. Each row checks the exit code, that the
// message names what the user gave, and that nothing outside the run's own
// files changed.
#include <sys/stat.h>

#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "magist3r/exe/cli_test_util.h"

namespace fs = std::filesystem;

namespace magist3r::clitest {
namespace {

struct Row {
  std::string name;
  // Damages the case's folder (scene in ROOT/scene, output ROOT/out).
  std::function<void(const fs::path& root)> setup;
  // Extra arguments; "SCENE" and "OUT" are replaced by the paths.
  std::vector<std::string> args;
  int code;                         // expected exit status
  std::vector<std::string> expect;  // in the output
  // Paths (relative to ROOT) the command may change; "*" any under out/.
  std::vector<std::string> may_change = {};
};

std::vector<std::string> Expand(const std::vector<std::string>& args, const fs::path& root) {
  std::vector<std::string> out;
  for (std::string a : args) {
    for (const auto& [key, value] : {std::pair<std::string, std::string>{"SCENE", (root / "scene").string()},
                                     {"OUT", (root / "out").string()}}) {
      const std::size_t at = a.find(key);
      if (at != std::string::npos) a.replace(at, key.size(), value);
    }
    out.push_back(a);
  }
  return out;
}

// A previous run of the scene in ROOT/out.
void PreviousRun(const fs::path& root) {
  fs::copy(SharedRunOfTinyScene() / "run", root / "out", fs::copy_options::recursive);
}

const std::string kData = std::string(MAGIST3R_SOURCE_DIR) + "/data/";
const std::string kMagmaDev = kData + "magma/parity/dev.json";

const std::vector<Row>& Rows() {
  static const std::vector<Row> rows = {
      // --- the output folder: never silently overwritten ---
      {"out holds a previous run", PreviousRun, {"--out", "OUT"}, 1,
       {"--out", "is not empty", "previous run", "--overwrite"}},
      {"out holds the user's files", [](const fs::path& root) {
         fs::create_directories(root / "out");
         WriteFile((root / "out/thesis.tex").string(), "mine\n");
       }, {"--out", "OUT"}, 1, {"--out", "not empty", "thesis.tex", "--overwrite"}},
      {"out is the dataset", nullptr, {"--out", "SCENE"}, 1, {"--out", "dataset folder"}},
      {"out inside the dataset", nullptr, {"--out", "SCENE/agent_0/run"}, 1, {"--out", "inside it"}},
      {"out is a file", [](const fs::path& root) { WriteFile((root / "out").string(), "x"); },
       {"--out", "OUT"}, 1, {"--out", "not a folder"}},
      {"out under /proc", nullptr, {"--out", "/proc/magist3r_cli_test/run"}, 1, {"--out", "/proc/magist3r_cli_test"}},
      // --- options validated at the edge, with their range ---
      {"stride longer than the video", nullptr, {"--stride", "1000", "--out", "OUT"}, 1,
       {"--stride 1000", "agent_0", "at most 23"}},
      {"width 1", nullptr, {"--width", "1", "--out", "OUT"}, 1, {"--width", "[16, 4096]"}},
      {"width 100000", nullptr, {"--width", "100000", "--out", "OUT"}, 1, {"--width", "got 100000"}},
      {"threads 100000", nullptr, {"--threads", "100000", "--out", "OUT"}, 1, {"--threads", "[0, 1024]"}},
      {"orb features 10^9", nullptr, {"--orb-features", "1000000000", "--out", "OUT"}, 1, {"--orb-features"}},
      {"no views a submap", nullptr, {"--loop-views", "0", "--out", "OUT"}, 1, {"--loop-views", "[1, 8]"}},
      {"min-conf 1e308", nullptr, {"--min-conf", "1e308", "--out", "OUT"}, 1, {"--min-conf"}},
      {"overlap as large as the window", nullptr, {"--overlap", "6", "--out", "OUT"}, 1, {"--overlap", "--window"}},
      {"inbox capacity -1", nullptr, {"--inbox-capacity", "-1", "--out", "OUT"}, 1, {"--inbox-capacity", "got -1"}},
      {"optimize loop interval -1", nullptr, {"--optimize-loop-interval", "-1", "--out", "OUT"}, 1,
       {"--optimize-loop-interval", "got -1"}},
      {"export obj", nullptr, {"--export", "obj", "--out", "OUT"}, 1, {"--export must be glb", "'obj'"}},
      {"min voxel frames 0", nullptr, {"--min-voxel-frames", "0", "--out", "OUT"}, 1,
       {"--min-voxel-frames", "[1, 1000]", "got 0"}},
      {"merge min inliers 1.5", nullptr, {"--merge-min-inliers", "1.5", "--out", "OUT"}, 1,
       {"--merge-min-inliers", "[0, 1]", "got 1.5"}},
      {"merge rms keep 0", nullptr, {"--merge-rms-keep", "0", "--out", "OUT"}, 1,
       {"--merge-rms-keep", "(0, 1]", "got 0"}},
      {"local optimization nodes -1", nullptr, {"--local-optimization-nodes", "-1", "--out", "OUT"}, 1,
       {"--local-optimization-nodes", ">= 0", "got -1"}},
      {"cloud max per query -2", nullptr, {"--cloud-max-per-query", "-2", "--out", "OUT"}, 1,
       {"--cloud-max-per-query", "got -2"}},
      {"loop guided min inliers -1", nullptr, {"--loop-guided-min-inliers", "-1", "--out", "OUT"}, 1,
       {"--loop-guided-min-inliers", "got -1"}},
      {"free-space view violation 2", nullptr, {"--free-space-max-view-violation", "2", "--out", "OUT"}, 1,
       {"--free-space-max-view-violation", "[0, 1]", "got 2"}},
      {"single-loop min views -1", nullptr, {"--single-loop-min-views", "-1", "--out", "OUT"}, 1,
       {"--single-loop-min-views", ">= 0", "got -1"}},
      {"link min views -1", nullptr, {"--link-min-views", "-1", "--out", "OUT"}, 1,
       {"--link-min-views", ">= 0", "got -1"}},
      {"refused link retry -2", nullptr, {"--refused-link-retry", "-2", "--out", "OUT"}, 1,
       {"--refused-link-retry", ">= 0", "got -2"}},
      {"link consensus maybe (CLI11's conversion error)", nullptr, {"--link-consensus", "maybe", "--out", "OUT"}, 104,
       {"--link-consensus", "maybe"}},
      {"loop proposals -1", nullptr, {"--loop-proposals", "-1", "--out", "OUT"}, 1,
       {"--loop-proposals", ">= 0", "got -1"}},
      {"proposal max angle 180", nullptr, {"--proposal-max-angle", "180", "--out", "OUT"}, 1,
       {"--proposal-max-angle", "(0, 180)", "got 180"}},
      {"pcm drift -0.1", nullptr, {"--pcm-drift", "-0.1", "--out", "OUT"}, 1, {"--pcm-drift", ">= 0", "got -0.1"}},
      {"revalidate links -1", nullptr, {"--revalidate-links", "-1", "--out", "OUT"}, 1,
       {"--revalidate-links", ">= 0", "got -1"}},
      {"free-space self margin 1", nullptr, {"--free-space-self-margin", "1", "--out", "OUT"}, 1,
       {"--free-space-self-margin", "[0, 1)", "got 1"}},
      {"joint max rotation 0", nullptr, {"--joint-max-rotation", "0", "--out", "OUT"}, 1,
       {"--joint-max-rotation", "(0, 180]", "got 0"}},
      {"joint fallback max rotation 200", nullptr, {"--joint-fallback-max-rotation", "200", "--out", "OUT"}, 1,
       {"--joint-fallback-max-rotation", "[0, 180]", "got 200"}},
      {"joint fallback points maybe (CLI11's conversion error)", nullptr,
       {"--joint-fallback-points", "maybe", "--out", "OUT"}, 104, {"--joint-fallback-points", "maybe"}},
      {"free-space depth width 8", nullptr, {"--free-space-depth-width", "8", "--out", "OUT"}, 1,
       {"--free-space-depth-width", ">= 16", "got 8"}},
      {"replay order from a missing run", nullptr, {"--replay-order", "SCENE/nothing_here", "--out", "OUT"}, 1,
       {"--replay-order", "nothing_here"}},
      {"replay order from a run.json without one", [](const fs::path& root) {
         WriteFile((root / "scene/old_run.json").string(), R"({"server": {"submaps": 3}})");
       }, {"--replay-order", "SCENE/old_run.json", "--out", "OUT"}, 1, {"--replay-order", "old_run.json", "server.order"}},
      {"unknown source", nullptr, {"--source", "magic", "--out", "OUT"}, 1, {"--source", "magic"}},
      // --- the loop descriptor ---
      {"unknown descriptor", nullptr, {"--descriptor", "netvlad", "--out", "OUT"}, 1, {"--descriptor", "netvlad", "salad"}},
      {"salad descriptor without weights", nullptr, {"--descriptor", "salad", "--out", "OUT"}, 1,
       {"--descriptor salad", "--salad-weights", "convert_salad_checkpoint.py"}},
      {"salad weights without the salad descriptor", nullptr, {"--salad-weights", "s.safetensors", "--out", "OUT"}, 1,
       {"--salad-weights", "--descriptor salad"}},
      {"salad descriptor on the dev weights", nullptr, {"--descriptor", "salad", "--salad-weights",
       kData + "salad/parity/dev.safetensors", "--salad-config", kData + "salad/parity/dev.json", "--no-eval", "--out",
       "OUT"}, 0, {"magist3r run: 2 agents"}, {"*"}},
      // --- the official pipeline (--preset official, --align magma) ---
      {"unknown preset", nullptr, {"--preset", "papr", "--out", "OUT"}, 1, {"--preset", "papr", "official", "paper"}},
      {"align magma without weights", nullptr, {"--align", "magma", "--out", "OUT"}, 1,
       {"--magma-weights", "convert_magma_checkpoint.py", "--magma-random-weights"}},
      {"magma weights without align magma", nullptr, {"--magma-weights", "m.safetensors", "--out", "OUT"}, 1,
       {"--magma-weights", "need --align magma"}},
      {"magma weights missing", nullptr, {"--preset", "official", "--magma-weights", "SCENE/none.safetensors", "--out",
                                          "OUT"}, 1, {"MAGMA weights file not found", "none.safetensors"}},
      {"official on a source without tokens", nullptr, {"--preset", "official", "--magma-random-weights",
       "--magma-config", kMagmaDev, "--width", "0", "--out", "OUT"}, 1, {"gives no 'vggt_tokens'", "--synthetic-tokens"}},
      {"vggt-omega source without weights", nullptr, {"--source", "vggt-omega", "--out", "OUT"}, 1,
       {"vggt-omega", "--weights", "convert_vggt_omega_checkpoint.py"}},
      {"vggt-omega weights for another source", nullptr, {"--vggt-omega-weights", "w.safetensors", "--out", "OUT"}, 1,
       {"--vggt-omega-weights", "--source vggt-omega"}},
      {"vggt-omega source on the dev weights", nullptr, {"--source", "vggt-omega", "--weights",
       kData + "vggt_omega/parity/dev.safetensors", "--vggt-omega-config", kData + "vggt_omega/parity/dev.json",
       "--no-eval", "--out", "OUT"}, 0, {"source vggt-omega"}, {"*"}},
      {"vggt-omega source without weights", nullptr, {"--preset", "official", "--source", "vggt-omega",
       "--magma-random-weights", "--magma-config", kMagmaDev, "--out", "OUT"}, 1,
       {"--vggt-omega-weights", "convert_vggt_omega_checkpoint.py"}},
      {"official on the release's backbones (small dev weights, random MAGMA)", [](const fs::path& root) {
         // A MAGMA configuration that reads the dev VGGT-Omega's 64-wide tokens (6 pose tokens) and the dev
         // SALAD's 32-wide ones, on 32x32 maps.
         WriteFile((root / "scene/magma_tiny.json").string(),
                   R"({"patch": 8, "enc_dim": 24, "dec_dim": 32, "dec_depth": 1, "dec_heads": 2, "l2w_res": 32,
                       "l2w_grid": 4, "num_pose_tokens": 6, "vggt_dim": 64, "salad_dim": 32,
                       "pose_head": {"dim_in": 32}})");
       }, {"--preset", "official", "--source", "vggt-omega", "--vggt-omega-weights", kData + "vggt_omega/parity/dev.safetensors",
           "--vggt-omega-config", kData + "vggt_omega/parity/dev.json", "--salad-weights",
           kData + "salad/parity/dev.safetensors", "--salad-config", kData + "salad/parity/dev.json",
           "--magma-random-weights", "--magma-config", "SCENE/magma_tiny.json", "--backbone-resolution", "64",
           "--stride", "1", "--frame-selection", "stride", "--no-eval", "--out", "OUT"}, 0, {"official pipeline (MAGMA at random weights), source vggt-omega"},
       {"*", "scene/magma_tiny.json"}},
      {"merge magma without weights", nullptr, {"--merge", "magma", "--out", "OUT"}, 1,
       {"--merge magma needs --magma-weights", "--magma-random-weights"}},
      {"merge magma without backbones", nullptr, {"--merge", "magma", "--magma-random-weights", "--out", "OUT"}, 1,
       {"--merge magma needs the backbones", "--vggt-omega-weights", "--salad-weights"}},
      {"official token backbones given by half", nullptr, {"--preset", "official", "--magma-random-weights",
       "--magma-config", kMagmaDev, "--vggt-omega-weights", "w.safetensors", "--out", "OUT"}, 1,
       {"need both --vggt-omega-weights and --salad-weights"}},
      {"official on simulated points with the backbones' tokens (magma-tiny, random)", nullptr,
       {"--preset", "official", "--vggt-omega-weights", kData + "vggt_omega/parity/dev.safetensors",
        "--vggt-omega-config", kData + "vggt_omega/parity/dev.json", "--salad-weights",
        kData + "salad/parity/dev.safetensors", "--salad-config", kData + "salad/parity/dev.json",
        "--magma-random-weights", "--magma-config", kData + "magma/magma_tiny.json", "--backbone-resolution", "64",
        "--stride", "1", "--frame-selection", "stride", "--width", "0", "--no-eval", "--out", "OUT"}, 0,
       {"official pipeline (MAGMA at random weights), source simulated"}, {"*"}},
      {"merge magma (magma-tiny, random)", nullptr,
       {"--merge", "magma", "--vggt-omega-weights", kData + "vggt_omega/parity/dev.safetensors",
        "--vggt-omega-config", kData + "vggt_omega/parity/dev.json", "--salad-weights",
        kData + "salad/parity/dev.safetensors", "--salad-config", kData + "salad/parity/dev.json",
        "--magma-random-weights", "--magma-config", kData + "magma/magma_tiny.json", "--backbone-resolution", "64",
        "--width", "0", "--no-eval", "--out", "OUT"}, 0, {"merge magma"}, {"*"}},
      {"official with random MAGMA and synthetic tokens", nullptr, {"--preset", "official", "--magma-random-weights",
       "--magma-config", kMagmaDev, "--synthetic-tokens", "--stride", "1", "--frame-selection", "stride", "--width", "0",
       "--sim-preset", "mild", "--out", "OUT"}, 0, {"official pipeline (MAGMA at random weights)", "2 anchor", "joint ATE"},
       {"*"}},
      {"official with recon.py's frame selection", nullptr, {"--preset", "official", "--magma-random-weights",
       "--magma-config", kMagmaDev, "--synthetic-tokens", "--width", "0", "--sim-preset", "mild", "--no-eval", "--out",
       "OUT"}, 0, {"frames selected by covisibility", "pair predictions"}, {"*"}},
      {"the paper's numbers", nullptr, {"--preset", "paper", "--magma-random-weights", "--magma-config", kMagmaDev,
       "--synthetic-tokens", "--stride", "1", "--frame-selection", "stride", "--width", "0", "--no-eval", "--out", "OUT"},
       0, {"windows of 10 every 5", "3 anchor"}, {"*"}},
      {"unknown frame selection", nullptr, {"--preset", "official", "--magma-random-weights", "--magma-config", kMagmaDev,
       "--synthetic-tokens", "--frame-selection", "every", "--out", "OUT"}, 1, {"--frame-selection", "every"}},
      // --- the dataset ---
      {"agent results is a file", [](const fs::path& root) {
         fs::remove_all(root / "scene/agent_1/results");
         WriteFile((root / "scene/agent_1/results").string(), "x");
       }, {"--out", "OUT"}, 1, {"agent_1", "results is not a folder", "--skip-bad-agents"}},
      {"agent results is a file, skipped", [](const fs::path& root) {
         fs::remove_all(root / "scene/agent_1/results");
         WriteFile((root / "scene/agent_1/results").string(), "x");
       }, {"--skip-bad-agents", "--no-eval", "--out", "OUT"}, 0, {"warning", "agent_1", "skipped"}, {"*"}},
      {"camera cx 1e308", [](const fs::path& root) {
         WriteFile((root / "scene/camera.json").string(),
                   R"({"width": 64, "height": 48, "fx": 32, "fy": 32, "cx": 1e308, "cy": 23.5})");
       }, {"--out", "OUT"}, 1, {"camera.json", "\"cx\""}},
      {"camera fx 1e-300", [](const fs::path& root) {
         WriteFile((root / "scene/camera.json").string(),
                   R"({"width": 64, "height": 48, "fx": 1e-300, "fy": 32, "cx": 31.5, "cy": 23.5})");
       }, {"--out", "OUT"}, 1, {"camera.json", "\"fx\""}},
      {"traj.txt is a FIFO", [](const fs::path& root) {
         fs::remove(root / "scene/agent_0/traj.txt");
         ASSERT_EQ(::mkfifo((root / "scene/agent_0/traj.txt").c_str(), 0600), 0);
       }, {"--out", "OUT"}, 1, {"traj.txt", "not a regular file"}},
      {"dataset is /dev/zero", nullptr, {"--dataset", "/dev/zero", "--out", "OUT"}, 1, {"/dev/zero"}},
      {"missing frame numbers", [](const fs::path& root) {
         fs::remove(root / "scene/agent_0/results/frame000005.jpg");
         fs::remove(root / "scene/agent_0/results/depth000005.png");
       }, {"--no-eval", "--out", "OUT"}, 0, {"1 of the frame numbers 0..23 have no image", "frame 5"}, {"*"}},
      {"corrupt depth: skipped by the run and by its evaluation", [](const fs::path& root) {
         const fs::path d = root / "scene/agent_0/results/depth000000.png";
         fs::resize_file(d, fs::file_size(d) / 2);
         fs::remove(root / "scene/gt_points.ply");  // the GT cloud from the depth maps
       }, {"--out", "OUT"}, 0, {"skipped frame 0", "depth000000.png", "depth map(s) could not be read", "report"}, {"*"}},
  };
  return rows;
}

class RunBadInput : public ::testing::TestWithParam<std::size_t> {};

TEST_P(RunBadInput, ExitCodeMessageAndNothingElseTouched) {
  const Row& row = Rows()[GetParam()];
  Scratch root("run_" + std::to_string(GetParam()));
  CopyTinyScene(root.path() / "scene");
  if (row.setup) row.setup(root.path());
  const Snapshot before = TakeSnapshot(root.path());
  std::vector<std::string> base = FastRunArgs();
  base.push_back("--dataset");
  base.push_back((root.path() / "scene").string());
  const std::vector<std::string> args = WithArgs(base, Expand(row.args, root.path()));
  // The limit only catches a hang: the vggt-omega row takes about a minute alone, more on a loaded machine.
  const CliResult r = RunMagist3r(args, 300);
  EXPECT_EQ(r.code, row.code) << row.name << "\n" << r.output;
  for (const std::string& want : row.expect)
    EXPECT_NE(r.output.find(want), std::string::npos) << row.name << ": no '" << want << "' in\n" << r.output;
  if (row.code != 0) EXPECT_EQ(r.output.find("terminate"), std::string::npos) << r.output;
  for (const std::string& c : Changed(before, TakeSnapshot(root.path()))) {
    const std::string path = c.substr(c.find(' ') + 1);
    bool allowed = false;
    for (const std::string& m : row.may_change)
      allowed = allowed || (m == "*" && (path == "out" || path.rfind("out/", 0) == 0)) || m == path;
    EXPECT_TRUE(allowed) << row.name << ": " << c;
  }
}

INSTANTIATE_TEST_SUITE_P(Rows, RunBadInput, ::testing::Range<std::size_t>(0, Rows().size()));

// --overwrite replaces the previous run's own files, including trajectories
// of agents this run does not have, and leaves the user's files alone.
TEST(RunOverwrite, ClearsThePreviousRunsFilesOnly) {
  Scratch root("overwrite");
  CopyTinyScene(root.path() / "scene");
  PreviousRun(root.path());
  auto agent_1_files = [&] {
    std::vector<std::string> files;
    for (const auto& e : fs::directory_iterator(root.path() / "out"))
      if (e.path().filename().string().rfind("agent_1.", 0) == 0) files.push_back(e.path().filename().string());
    return files;
  };
  ASSERT_FALSE(agent_1_files().empty());  // agent_1.tum or agent_1.componentK.tum
  WriteFile((root.path() / "out/notes.txt").string(), "mine\n");
  std::vector<std::string> args = FastRunArgs();
  for (const std::string& a : std::vector<std::string>{"--no-eval", "--agents", "agent_0", "--dataset", (root.path() / "scene").string(),
                               "--out", (root.path() / "out").string()})
    args.push_back(a);
  CliResult r = RunMagist3r(args);
  EXPECT_EQ(r.code, 1) << r.output;
  args.push_back("--overwrite");
  r = RunMagist3r(args);
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_TRUE(agent_1_files().empty()) << "stale trajectory of the previous run: " << agent_1_files()[0];
  EXPECT_TRUE(fs::exists(root.path() / "out/agent_0.tum"));
  EXPECT_EQ(ReadFile((root.path() / "out/notes.txt").string()), "mine\n");
  EXPECT_NE(r.output.find("notes.txt"), std::string::npos) << r.output;  // named as left alone
}

// run.json records the order the server served the submaps in (its logical
// clock); --replay-order serves that order again and writes it again.
TEST(RunReplay, TheServersOrderIsRecordedAndReplayed) {
  Scratch root("replay");
  const fs::path first = SharedRunOfTinyScene() / "run";
  const nlohmann::json run = nlohmann::json::parse(ReadFile((first / "run.json").string()));
  ASSERT_TRUE(run["server"]["order"].is_array());
  const nlohmann::json& order = run["server"]["order"];
  ASSERT_EQ(static_cast<int>(order.size()), run["server"]["submaps"].get<int>());
  std::vector<std::string> args = FastRunArgs();
  for (const std::string& a : std::vector<std::string>{"--no-eval", "--dataset", (SharedRunOfTinyScene() / "scene").string(),
                               "--replay-order", first.string(), "--out", (root.path() / "out").string()})
    args.push_back(a);
  const CliResult r = RunMagist3r(args);
  ASSERT_EQ(r.code, 0) << r.output;
  const nlohmann::json again = nlohmann::json::parse(ReadFile((root.path() / "out/run.json").string()));
  const nlohmann::json& replayed = again["server"]["order"];
  ASSERT_EQ(replayed.size(), order.size());
  for (std::size_t i = 0; i < order.size(); ++i) {
    EXPECT_EQ(replayed[i][0], order[i][0]) << i;
    EXPECT_EQ(replayed[i][1], order[i][1]) << i;
    EXPECT_EQ(replayed[i][2], "replay") << i;
  }
  EXPECT_EQ(ReadFile((root.path() / "out/agent_0.tum").string()), ReadFile((first / "agent_0.tum").string()));
}

// A path that is not UTF-8 is written to run.json (replaced characters),
// never an empty run.json and a JSON library error.
TEST(RunOutput, NonUtf8PathStillWritesRunJson) {
  Scratch root("utf8");
  const fs::path scene = root.path() / "sc\xff\xfe" "ene";
  CopyTinyScene(scene);
  std::vector<std::string> args = FastRunArgs();
  for (const std::string& a : std::vector<std::string>{"--no-eval", "--dataset", scene.string(), "--out", (root.path() / "o\xffut").string()})
    args.push_back(a);
  const CliResult r = RunMagist3r(args);
  ASSERT_EQ(r.code, 0) << r.output;
  const std::string text = ReadFile((root.path() / "o\xffut/run.json").string());
  ASSERT_FALSE(text.empty());
  EXPECT_NO_THROW(nlohmann::json::parse(text));
}

}  // namespace
}  // namespace magist3r::clitest
