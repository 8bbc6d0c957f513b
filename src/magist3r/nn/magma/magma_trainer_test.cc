// MAGMA's trainer: each loss term against a value computed by hand, a few
// optimiser steps that lower the loss, resume that takes the same next step
// as an uninterrupted run, and the errors for bad checkpoints.
#include "magist3r/nn/magma/magma_trainer.h"

#include <cmath>
#include <filesystem>
#include <fstream>
#include <random>

#include <arpa/inet.h>
#include <netinet/in.h>
#include <signal.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "magist3r/io/safetensors.h"
#include "magist3r/nn/magma/magma_runner.h"
#include "magist3r/util/check.h"

namespace magist3r {
namespace {

using ::testing::HasSubstr;

const std::string kDevConfig = std::string(MAGIST3R_SOURCE_DIR) + "/data/magma/parity/dev.json";

void SetIdentity(float* m, int n) {
  for (int r = 0; r < n; ++r)
    for (int c = 0; c < n; ++c) m[r * n + c] = r == c ? 1.0f : 0.0f;
}

// Ground-truth arrays of v views of res x res, poses identity, fx = fy = 1 and
// the principal point at (0.5, 0.5).
MagmaTrainSample Skeleton(int refs, int news, int res) {
  MagmaTrainSample s;
  s.num_refs = refs;
  s.num_new = news;
  s.res = res;
  const std::size_t v = refs + news, px = static_cast<std::size_t>(res) * res;
  s.gt_pts.assign(v * px * 3, 0.0f);
  s.gt_cam_pts.assign(v * px * 3, 0.0f);
  s.gt_valid.assign(v * px, 1);
  s.gt_c2w.assign(v * 16, 0.0f);
  s.gt_intrinsics.assign(v * 9, 0.0f);
  for (std::size_t i = 0; i < v; ++i) {
    SetIdentity(&s.gt_c2w[i * 16], 4);
    float* k = &s.gt_intrinsics[i * 9];
    SetIdentity(k, 3);
    k[2] = k[5] = 0.5f;
  }
  s.origin = "test sample";
  return s;
}

MagmaTrainOptions Options() {
  MagmaTrainOptions o;
  o.num_threads = 1;
  return o;
}

TEST(MagmaLosses, RegressionIsConfidenceWeightedOnScaleNormalisedPoints) {
  // One pixel per view: ground truth (3, 0, 4) and (0, 0, 5), mean distance 5;
  // prediction (6, 0, 8) and (0, 0, 20), mean distance 15. Normalised, both
  // pixels are 1/3 off; confidence 2: 2 / 3 - log 2.
  MagmaTrainSample s = Skeleton(1, 1, 1);
  s.gt_pts = {3, 0, 4, 0, 0, 5};
  s.gt_cam_pts = s.gt_pts;
  const std::vector<float> pts = {6, 0, 8, 0, 0, 20}, conf = {2, 2};
  std::vector<float> pose(18, 0.0f);
  const MagmaLossValues v = MagmaLossesOf(s, pts, conf, pose, 1, 0, Options());
  EXPECT_NEAR(v.reg, 2.0 / 3.0 - std::log(2.0), 1e-6);
  // beta scales the log term; an invalid pixel is left out.
  MagmaTrainOptions o = Options();
  o.beta = 0.5;
  s.gt_valid = {1, 0};
  const MagmaLossValues w = MagmaLossesOf(s, pts, conf, pose, 1, 0, o);
  // Only view 0: ẑ = 5, z = 10: (0.6, 0, 0.8) against itself.
  EXPECT_NEAR(w.reg, 0.0 - 0.5 * std::log(2.0), 1e-6);
}

TEST(MagmaLosses, PoseIsTheNormOfTheEncodingErrorWithTranslationOverTheSceneScale) {
  MagmaTrainSample s = Skeleton(1, 1, 1);
  s.gt_pts = {0, 0, 5, 0, 0, 5};  // ẑ = 5
  s.gt_cam_pts = s.gt_pts;
  s.gt_c2w[16 + 11] = -10.0f;  // view 1 sits at z = -10: camera-from-global translation +10, 2 after / ẑ
  const float fov = static_cast<float>(2.0 * std::atan(0.5));  // 1 px, f = 1
  std::vector<float> pose = {3, 4, 0, 0, 0, 0, 1, fov, fov,   // view 0: 5 off in translation
                             0, 0, 2, 0, 0, 0, 1, fov, fov};  // view 1: exact
  const std::vector<float> pts = s.gt_pts, conf = {1, 1};
  EXPECT_NEAR(MagmaLossesOf(s, pts, conf, pose, 1, 0, Options()).pose, 2.5, 1e-6);
  pose[16] += 0.3f;  // fov_h of view 1
  EXPECT_NEAR(MagmaLossesOf(s, pts, conf, pose, 1, 0, Options()).pose, (5.0 + 0.3) / 2, 1e-6);
}

TEST(MagmaLosses, GeometricConsistencyComparesViewsPlacedWithTheirPredictedPoses) {
  // Two views of a fronto-parallel plane at depth 2 from the same camera:
  // every pixel of view 1 lands on the same pixel of view 0. Predicted poses:
  // view 1 shifted by 0.1 in x (camera from global), view 0 exact, so every
  // placed point differs by 0.1 (pose translations are in ẑ units).
  MagmaTrainSample s = Skeleton(1, 1, 2);
  for (int v = 0; v < 2; ++v)
    for (int y = 0; y < 2; ++y)
      for (int x = 0; x < 2; ++x) {
        const std::size_t i = (v * 4 + y * 2 + x) * 3;
        s.gt_cam_pts[i] = (x - 0.5f) * 2;
        s.gt_cam_pts[i + 1] = (y - 0.5f) * 2;
        s.gt_cam_pts[i + 2] = 2;
      }
  s.gt_pts = s.gt_cam_pts;
  std::vector<float> pose(18, 0.0f);
  pose[6] = pose[15] = 1;  // identity quaternions
  pose[9] = 0.1f;
  const std::vector<float> pts = s.gt_pts, conf(8, 1.0f);
  EXPECT_NEAR(MagmaLossesOf(s, pts, conf, pose, 1, 0, Options()).geo, 0.1, 1e-6);
  // A rotation of view 0 by 90 degrees about z moves its placed points: with
  // q = (0, 0, sin 45, cos 45) the camera-from-global rotation R maps x to y,
  // and R^T maps the lifted point (a, b, 2) / ẑ to (b, -a, 2) / ẑ.
  pose[0 + 5] = pose[0 + 6] = static_cast<float>(std::sqrt(0.5));
  pose[9] = 0;
  const double zh = std::sqrt(1.0 + 1.0 + 4.0);  // every point at distance sqrt(6)
  // |(a, b) - (b, -a)| = sqrt(2) |(a, b)| = 2 for |a| = |b| = 1.
  EXPECT_NEAR(MagmaLossesOf(s, pts, conf, pose, 1, 0, Options()).geo, 2.0 / zh, 1e-5);
  // No visible pixel (view 0's depth disagrees): the term is 0.
  for (int i = 0; i < 4; ++i) s.gt_cam_pts[i * 3 + 2] = 3;
  EXPECT_EQ(MagmaLossesOf(s, pts, conf, pose, 1, 0, Options()).geo, 0.0);
}

TEST(MagmaLosses, PoseEncodingMatchesVggtsConvention) {
  // 90 degrees about z, translation (1, 2, 3), f = 100 on 200 x 100.
  const double m[16] = {0, -1, 0, 1, 1, 0, 0, 2, 0, 0, 1, 3, 0, 0, 0, 1};
  const double k[9] = {100, 0, 100, 0, 100, 50, 0, 0, 1};
  const std::vector<float> e = PoseEncodingOf(m, k, 200, 100, 2.0);
  ASSERT_EQ(e.size(), 9u);
  EXPECT_NEAR(e[0], 0.5, 1e-6);
  EXPECT_NEAR(e[2], 1.5, 1e-6);
  EXPECT_NEAR(e[5], std::sqrt(0.5), 1e-6);  // z
  EXPECT_NEAR(e[6], std::sqrt(0.5), 1e-6);  // w >= 0
  EXPECT_NEAR(e[7], 2 * std::atan(0.5), 1e-6);  // fov_h: height 100, fy 100
  EXPECT_NEAR(e[8], 2 * std::atan(1.0), 1e-6);  // fov_w: width 200
}

// A merge on the dev configuration (32 px, 4x4 tokens): a plane seen by a
// reference and by a new view 0.3 to the side; tokens random, seeded.
MagmaTrainSample DevSample(std::uint32_t seed) {
  const MagmaConfig c = MagmaConfig::FromFile(kDevConfig);
  const int res = c.l2w_res;
  MagmaTrainSample s = Skeleton(1, 1, res);
  const std::size_t px = static_cast<std::size_t>(res) * res;
  for (int v = 0; v < 2; ++v) {
    float* k = &s.gt_intrinsics[v * 9];
    k[0] = k[4] = static_cast<float>(res);
    k[2] = k[5] = res / 2.0f;
    s.gt_c2w[v * 16 + 3] = v * 0.3f;
    for (std::size_t i = 0; i < px; ++i) {
      const float x = static_cast<float>(i % res), y = static_cast<float>(i / res);
      const float z = 2.0f + 0.5f * x / res;
      const float cam[3] = {(x - res / 2.0f) / res * z, (y - res / 2.0f) / res * z, z};
      for (int a = 0; a < 3; ++a) {
        s.gt_cam_pts[(v * px + i) * 3 + a] = cam[a];
        s.gt_pts[(v * px + i) * 3 + a] = cam[a] + (a == 0 ? v * 0.3f : 0.0f);
      }
    }
  }
  s.ref_pts.assign(s.gt_pts.begin(), s.gt_pts.begin() + px * 3);
  s.src_pts.assign(s.gt_cam_pts.begin() + px * 3, s.gt_cam_pts.end());
  for (float& p : s.ref_pts) p /= 2.0f;
  for (float& p : s.src_pts) p /= 2.0f;
  std::mt19937 rng(seed);
  std::normal_distribution<float> normal;
  auto random = [&](std::size_t n) {
    std::vector<float> x(n);
    for (float& e : x) e = normal(rng);
    return x;
  };
  s.vggt_tokens = random(2 * c.num_tokens() * c.vggt_dim);
  s.pose_tokens = random(2 * c.num_pose_tokens * c.vggt_dim);
  s.salad_tokens = random(2 * c.num_tokens() * c.salad_dim);
  return s;
}

MagmaTrainOptions DevOptions() {
  MagmaTrainOptions o = Options();
  o.config = kDevConfig;
  o.lr = 1e-3;
  o.warmup_steps = 2;
  o.total_steps = 30;
  o.seed = 7;
  return o;
}

TEST(MagmaTrainer, AFewStepsOnATinyBatchLowerTheLoss) {
  const MagmaTrainSample a = DevSample(1), b = DevSample(2);
  auto trainer = MagmaTrainer::Create(DevOptions());
  const std::vector<const MagmaTrainSample*> batch = {&a, &b};
  const MagmaLossValues before = trainer->Evaluate(batch);
  for (int i = 0; i < 25; ++i) trainer->Step(batch);
  const MagmaLossValues after = trainer->Evaluate(batch);
  EXPECT_EQ(trainer->step(), 25);
  EXPECT_TRUE(std::isfinite(before.total));
  EXPECT_LT(after.total, before.total - 0.2 * std::abs(before.total)) << before.total << " -> " << after.total;
  EXPECT_LT(after.pose, before.pose);
}

// bf16 autocast (here on the CPU): the first step's loss is float32's within
// bf16's precision, and the steps lower the loss as they do in float32.
TEST(MagmaTrainer, Bf16MixedPrecisionTrainsLikeFloat32) {
  const MagmaTrainSample a = DevSample(1), b = DevSample(2);
  const std::vector<const MagmaTrainSample*> batch = {&a, &b};
  MagmaTrainOptions o = DevOptions();
  auto fp32 = MagmaTrainer::Create(o);
  o.mixed_precision = "bf16";
  auto bf16 = MagmaTrainer::Create(o);
  const MagmaLossValues first32 = fp32->Step(batch), first16 = bf16->Step(batch);
  EXPECT_NE(first16.total, first32.total);  // bf16 did run
  EXPECT_NEAR(first16.total, first32.total, 0.03 * std::abs(first32.total));
  EXPECT_NEAR(first16.grad_norm, first32.grad_norm, 0.1 * first32.grad_norm);
  for (int i = 0; i < 15; ++i) bf16->Step(batch);
  const MagmaLossValues after = bf16->Evaluate(batch);
  EXPECT_LT(after.total, first16.total - 0.2 * std::abs(first16.total)) << first16.total << " -> " << after.total;
  o.mixed_precision = "fp16";
  try {
    MagmaTrainer::Create(o);
    FAIL() << "fp16 accepted";
  } catch (const Error& e) {
    EXPECT_THAT(e.what(), HasSubstr("--mixed-precision must be off or bf16"));
  }
}

TEST(MagmaTrainer, ScheduleWarmsUpThenDecaysToTheFloor) {
  MagmaTrainOptions o = DevOptions();
  o.lr = 1e-3;
  o.warmup_steps = 10;
  o.total_steps = 110;
  o.min_lr_ratio = 0.1;
  auto t = MagmaTrainer::Create(o);
  EXPECT_NEAR(t->LearningRate(0), 1e-4, 1e-12);
  EXPECT_NEAR(t->LearningRate(9), 1e-3, 1e-12);
  EXPECT_NEAR(t->LearningRate(60), 1e-4 + 0.5 * 9e-4, 1e-12);  // half way down the cosine
  EXPECT_NEAR(t->LearningRate(110), 1e-4, 1e-12);
  EXPECT_NEAR(t->LearningRate(500), 1e-4, 1e-12);
}

TEST(MagmaTrainer, ResumeTakesTheSameNextStepAsAnUninterruptedRun) {
  const std::string dir = ::testing::TempDir() + "/magma_resume";
  std::filesystem::create_directories(dir);
  const MagmaTrainSample a = DevSample(1), b = DevSample(2);
  const std::vector<const MagmaTrainSample*> batch = {&a, &b};
  auto straight = MagmaTrainer::Create(DevOptions());
  straight->Step(batch);
  straight->Step(batch);
  straight->SaveCheckpoint(dir + "/ckpt.safetensors");
  const MagmaLossValues next = straight->Step(batch);
  straight->SaveWeights(dir + "/straight.safetensors");

  auto resumed = MagmaTrainer::Resume(dir + "/ckpt.safetensors", DevOptions());
  EXPECT_EQ(resumed->step(), 2);
  const MagmaLossValues again = resumed->Step(batch);
  resumed->SaveWeights(dir + "/resumed.safetensors");
  EXPECT_EQ(again.total, next.total);
  EXPECT_EQ(again.lr, next.lr);
  auto x = SafetensorsFile::Open(dir + "/straight.safetensors");
  auto y = SafetensorsFile::Open(dir + "/resumed.safetensors");
  ASSERT_EQ(x->Names(), y->Names());
  for (const std::string& name : x->Names()) EXPECT_EQ(x->Get(name).ToFloat(), y->Get(name).ToFloat()) << name;

  // The weights-only file is what MagmaRunner loads.
  MagmaRunnerOptions ro;
  ro.weights = dir + "/resumed.safetensors";
  ro.config = kDevConfig;
  EXPECT_NO_THROW(MagmaRunner::Create(ro));
}

// Data-parallel training over two real processes on loopback (c10d Gloo):
// the test re-runs its own binary as rank 1. Three samples per step, so the
// shares are uneven (rank 0 computes samples 0 and 2, rank 1 sample 1). Both
// ranks end with the same weights, and those are the weights of one process
// given the whole batch, up to the order of the float sums.
constexpr const char* kRankVariable = "MAGIST3R_TEST_DATA_PARALLEL_RANK1";

int FreeLoopbackPort() {
  const int fd = socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  a.sin_port = 0;
  socklen_t len = sizeof a;
  const bool ok = bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0 &&
                  getsockname(fd, reinterpret_cast<sockaddr*>(&a), &len) == 0;
  close(fd);
  return ok ? ntohs(a.sin_port) : 0;
}

TEST(MagmaTrainer, DataParallelOverTwoProcessesTakesTheStepsOfOneProcess) {
  if (!MagmaDataParallelAvailable()) GTEST_SKIP() << "built without c10d Gloo (libgloo-dev)";
  const char* child = std::getenv(kRankVariable);
  const std::string dir = child ? std::string(child) : ::testing::TempDir() + "/magma_data_parallel";
  const MagmaTrainSample a = DevSample(1), b = DevSample(2), c = DevSample(3);
  const std::vector<const MagmaTrainSample*> batch = {&a, &b, &c};
  auto train = [&](MagmaTrainOptions o, const std::string& weights) {
    auto t = MagmaTrainer::Create(o);
    std::vector<MagmaLossValues> v;
    for (int i = 0; i < 3; ++i) v.push_back(t->Step(batch));
    t->SaveWeights(weights);
    return v;
  };
  MagmaTrainOptions o = DevOptions();
  o.data_parallel.world_size = 2;
  if (child) {  // rank 1, started by rank 0 below
    std::ifstream port_file(dir + "/port");
    std::string master;
    port_file >> master;
    o.data_parallel.rank = 1;
    o.data_parallel.master = master;
    o.data_parallel.timeout_seconds = 60;
    train(o, dir + "/rank1.safetensors");
    return;
  }
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  const int port = FreeLoopbackPort();
  ASSERT_GT(port, 0);
  o.data_parallel.master = "127.0.0.1:" + std::to_string(port);
  o.data_parallel.timeout_seconds = 60;
  std::ofstream(dir + "/port") << o.data_parallel.master << "\n";
  // Rank 1: this binary, this test only.
  const std::string self = std::filesystem::read_symlink("/proc/self/exe");
  const std::string filter = "--gtest_filter=MagmaTrainer.DataParallelOverTwoProcessesTakesTheStepsOfOneProcess";
  std::vector<std::string> env_strings = {std::string(kRankVariable) + "=" + dir};
  for (char** e = environ; *e != nullptr; ++e) env_strings.emplace_back(*e);
  std::vector<char*> envp, argv = {const_cast<char*>(self.c_str()), const_cast<char*>(filter.c_str()), nullptr};
  for (std::string& e : env_strings) envp.push_back(e.data());
  envp.push_back(nullptr);
  const pid_t pid = fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    execve(self.c_str(), argv.data(), envp.data());
    _exit(127);
  }
  std::vector<MagmaLossValues> parallel;
  try {
    parallel = train(o, dir + "/rank0.safetensors");
  } catch (const std::exception& e) {
    kill(pid, SIGKILL);
    waitpid(pid, nullptr, 0);
    FAIL() << e.what();
  }
  int status = 0;
  ASSERT_EQ(waitpid(pid, &status, 0), pid);
  ASSERT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << "rank 1 failed (status " << status << ")";

  const std::vector<MagmaLossValues> one = train(DevOptions(), dir + "/one.safetensors");
  for (int i = 0; i < 3; ++i) {
    EXPECT_NEAR(parallel[i].total, one[i].total, 1e-5 * std::abs(one[i].total)) << "step " << i;
    EXPECT_NEAR(parallel[i].geo, one[i].geo, 1e-5 * std::abs(one[i].geo) + 1e-9) << "step " << i;
    EXPECT_NEAR(parallel[i].grad_norm, one[i].grad_norm, 1e-4 * one[i].grad_norm) << "step " << i;
  }
  auto r0 = SafetensorsFile::Open(dir + "/rank0.safetensors");
  auto r1 = SafetensorsFile::Open(dir + "/rank1.safetensors");
  auto single = SafetensorsFile::Open(dir + "/one.safetensors");
  ASSERT_EQ(r0->Names(), single->Names());
  double worst = 0, moved = 0;
  for (const std::string& name : r0->Names()) {
    const std::vector<float> x = r0->Get(name).ToFloat(), y = r1->Get(name).ToFloat(), z = single->Get(name).ToFloat();
    EXPECT_EQ(x, y) << name << ": the ranks' weights differ";
    for (std::size_t i = 0; i < x.size(); ++i) worst = std::max(worst, static_cast<double>(std::abs(x[i] - z[i])));
  }
  // Three steps at lr 1e-3 move the weights by about 3e-3; the data-parallel
  // run must land on the one-process run's weights far closer than that.
  auto init = MagmaTrainer::Create(DevOptions());
  init->SaveWeights(dir + "/init.safetensors");
  auto w_init = SafetensorsFile::Open(dir + "/init.safetensors");
  for (const std::string& name : single->Names()) {
    const std::vector<float> x = single->Get(name).ToFloat(), y = w_init->Get(name).ToFloat();
    for (std::size_t i = 0; i < x.size(); ++i) moved = std::max(moved, static_cast<double>(std::abs(x[i] - y[i])));
  }
  EXPECT_GT(moved, 1e-3);
  EXPECT_LT(worst, 1e-5) << "largest difference to the one-process weights";
}

TEST(MagmaTrainer, DataParallelOptionsAreNamed) {
  MagmaTrainOptions o = DevOptions();
  o.data_parallel.world_size = 2;
  o.data_parallel.rank = 2;
  try {
    MagmaTrainer::Create(o);
    FAIL() << "rank 2 of 2 accepted";
  } catch (const Error& e) {
    EXPECT_THAT(e.what(), HasSubstr("--rank must be in [0, --world-size 2), got 2"));
  }
  o.data_parallel.rank = 1;
  o.data_parallel.master = "no-port";
  try {
    MagmaTrainer::Create(o);
    FAIL() << "a master without a port accepted";
  } catch (const Error& e) {
    EXPECT_THAT(e.what(), HasSubstr(MagmaDataParallelAvailable() ? "--master: expected HOST:PORT" : "libgloo-dev"));
  }
}

std::string ResumeError(const std::string& path, const MagmaTrainOptions& o) {
  try {
    MagmaTrainer::Resume(path, o);
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

TEST(MagmaTrainer, CorruptOrMismatchedCheckpointsAreClearErrors) {
  const std::string dir = ::testing::TempDir() + "/magma_bad_ckpt";
  std::filesystem::create_directories(dir);
  const std::string garbage = dir + "/garbage.safetensors";
  std::ofstream(garbage) << "not a safetensors file at all";
  EXPECT_THAT(ResumeError(garbage, DevOptions()), HasSubstr("garbage.safetensors is not a readable checkpoint"));
  EXPECT_THAT(ResumeError(dir + "/absent.safetensors", DevOptions()), HasSubstr("checkpoint not found"));

  auto t = MagmaTrainer::Create(DevOptions());
  t->SaveWeights(dir + "/weights.safetensors");
  EXPECT_THAT(ResumeError(dir + "/weights.safetensors", DevOptions()),
              HasSubstr("is not a MAGMA training checkpoint"));
  t->SaveCheckpoint(dir + "/ckpt.safetensors");
  MagmaTrainOptions other = DevOptions();
  other.config = dir + "/other.json";
  std::ofstream(other.config) << R"({"patch": 8, "enc_dim": 24, "dec_dim": 32, "dec_depth": 1, "dec_heads": 2,
    "l2w_res": 32, "l2w_grid": 4, "num_pose_tokens": 3, "vggt_dim": 40, "salad_dim": 24, "pose_head": {"dim_in": 32}})";
  EXPECT_THAT(ResumeError(dir + "/ckpt.safetensors", other), HasSubstr("another MAGMA configuration"));

  // A truncated checkpoint names the file.
  {
    std::ifstream in(dir + "/ckpt.safetensors", std::ios::binary);
    std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    std::ofstream(dir + "/cut.safetensors", std::ios::binary) << bytes.substr(0, bytes.size() / 2);
  }
  EXPECT_THAT(ResumeError(dir + "/cut.safetensors", DevOptions()), HasSubstr("cut.safetensors"));
}

TEST(MagmaTrainer, BadOptionsAndSamplesAreNamed) {
  MagmaTrainOptions o = DevOptions();
  o.lr = 0;
  EXPECT_THROW(
      {
        try {
          MagmaTrainer::Create(o);
        } catch (const Error& e) {
          EXPECT_THAT(e.what(), HasSubstr("--lr"));
          throw;
        }
      },
      Error);
  auto t = MagmaTrainer::Create(DevOptions());
  MagmaTrainSample s = DevSample(1);
  s.salad_tokens.pop_back();
  try {
    t->Step({&s});
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_THAT(e.what(), HasSubstr("test sample: training sample array salad_tokens"));
  }
}

}  // namespace
}  // namespace magist3r
