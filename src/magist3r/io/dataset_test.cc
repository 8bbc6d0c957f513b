// Dataset readers on hand-made fixtures written into a temporary folder.
#include "magist3r/io/dataset.h"

#include <sys/stat.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <functional>
#include <numbers>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include "io_test_util.h"
#include "magist3r/io/camera_json.h"
#include "magist3r/io/dataset_formats.h"
#include "magist3r/io/file_utils.h"
#include "magist3r/io/image_cv.h"
#include "magist3r/io/image_io.h"
#include "magist3r/io/trajectory.h"
#include "magist3r/util/strings.h"

namespace fs = std::filesystem;

namespace magist3r {
namespace {

using testing::PatternImage;
using testing::TempDir;
using testing::WriteText;

Rigid3d AgentPose(int agent, int i) {
  const Eigen::Quaterniond q(Eigen::AngleAxisd(0.1 * i + agent, Eigen::Vector3d(0, 1, 0)));
  return Rigid3d(q, Eigen::Vector3d(0.5 * i, agent, -0.25 * i));
}

DepthImage TestDepth(int w, int h, int i) {
  DepthImage d(w, h, 1);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) d.at(x, y) = 1.0f + 0.5f * i + 0.01f * x + 0.02f * y;
  d.at(0, 0) = 0;  // one invalid pixel
  return d;
}

std::string PoseLine(const Rigid3d& p) {
  const Eigen::Matrix4d m = p.ToMatrix4();
  std::string s;
  for (int i = 0; i < 16; ++i) s += (i ? " " : "") + FormatDouble(m(i / 4, i % 4));
  return s + "\n";
}

struct ReplicaSpec {
  std::vector<std::string> agents = {"agent_0", "agent_1"};
  int frames = 3;
  int width = 16, height = 12;
  bool camera_json = true;
  int poses = 4;  // per agent; more than frames is allowed
};

// SCENE/<agent>/results/frame%06d.jpg, depth%06d.png; SCENE/<agent>/traj.txt.
void MakeReplicaScene(const fs::path& scene, const ReplicaSpec& spec) {
  for (std::size_t a = 0; a < spec.agents.size(); ++a) {
    const fs::path agent = scene / spec.agents[a];
    fs::create_directories(agent / "results");
    for (int i = 0; i < spec.frames; ++i) {
      char name[64];
      std::snprintf(name, sizeof(name), "frame%06d.jpg", i);
      WriteRgbImage((agent / "results" / name).string(),
                    PatternImage(spec.width, spec.height, i + 10 * a));
      std::snprintf(name, sizeof(name), "depth%06d.png", i);
      WriteDepthPng((agent / "results" / name).string(), TestDepth(spec.width, spec.height, i),
                    6553.5);
    }
    std::string traj;
    for (int i = 0; i < spec.poses; ++i) traj += PoseLine(AgentPose(a, i));
    WriteText((agent / "traj.txt").string(), traj);
  }
  if (spec.camera_json)
    WriteCameraJson((scene / "camera.json").string(),
                    PinholeCamera(20, 21, 7.5, 5.5, spec.width, spec.height));
}

std::string ReadFileText(const std::string& path) {
  std::ifstream in(path);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

void ExpectPoseNear(const Rigid3d& a, const Rigid3d& b) {
  EXPECT_LT((a.translation - b.translation).norm(), 1e-9);
  EXPECT_LT(RotationAngle(a.rotation, b.rotation), 1e-9);
}

TEST(ReplicaDataset, ReadsAgentsFramesDepthPosesAndCamera) {
  TempDir tmp;
  MakeReplicaScene(tmp.path() / "office0", {});
  const auto ds = OpenDataset(tmp / "office0");
  EXPECT_EQ(ds->format, "replica");
  ASSERT_EQ(ds->agents.size(), 2u);
  const AgentSequence& a1 = ds->Agent("agent_1");
  EXPECT_EQ(a1.name(), "agent_1");
  EXPECT_EQ(a1.NumFrames(), 3);
  EXPECT_TRUE(a1.HasDepth());
  EXPECT_TRUE(a1.HasGroundTruth());
  EXPECT_DOUBLE_EQ(a1.Timestamp(2), 2.0 / 30.0);
  EXPECT_EQ(a1.Camera().fy, 21);
  EXPECT_EQ(a1.Camera().width, 16);
  const RgbImage rgb = a1.ReadRgb(1);
  EXPECT_EQ(rgb.width, 16);
  EXPECT_NEAR(rgb.at(15, 0, 0), 255, 12);  // red ramps up along x
  const DepthImage d = a1.ReadDepth(2);
  EXPECT_EQ(d.at(0, 0), 0.0f);
  EXPECT_NEAR(d.at(3, 4), TestDepth(16, 12, 2).at(3, 4), 1.0 / 6553.5);
  ExpectPoseNear(*a1.GroundTruthWorldFromCam(2), AgentPose(1, 2));
  EXPECT_TRUE(EndsWith(a1.FrameSource(1), "agent_1/results/frame000001.jpg"));
}

TEST(ReplicaDataset, StrideKeepsSourceTimestampsAndPoses) {
  TempDir tmp;
  ReplicaSpec spec;
  spec.frames = 5;
  spec.poses = 5;
  MakeReplicaScene(tmp.path(), spec);
  DatasetOptions opt;
  opt.stride = 2;
  const auto ds = OpenDataset(tmp.path().string(), opt);
  const AgentSequence& a = *ds->agents[0];
  ASSERT_EQ(a.NumFrames(), 3);  // source frames 0, 2, 4
  EXPECT_DOUBLE_EQ(a.Timestamp(1), 2.0 / 30.0);
  ExpectPoseNear(*a.GroundTruthWorldFromCam(2), AgentPose(0, 4));
  EXPECT_TRUE(EndsWith(a.FrameSource(2), "frame000004.jpg"));
}

TEST(ReplicaDataset, DefaultIntrinsicsReplicaAndAria) {
  TempDir tmp;
  ReplicaSpec spec;
  spec.agents = {"a"};
  spec.frames = 1;
  spec.poses = 1;
  spec.camera_json = false;
  spec.width = 512;
  spec.height = 512;
  MakeReplicaScene(tmp.path() / "aria", spec);
  auto ds = OpenDataset(tmp / "aria");
  EXPECT_EQ(ds->format, "aria");
  EXPECT_EQ(ds->agents[0]->Camera().fx, 280);
  EXPECT_EQ(ds->agents[0]->Camera().cx, 255.5);

  spec.width = 1200;
  spec.height = 680;
  MakeReplicaScene(tmp.path() / "replica", spec);
  ds = OpenDataset(tmp / "replica");
  EXPECT_EQ(ds->format, "replica");
  const PinholeCamera c = ds->agents[0]->Camera();
  EXPECT_EQ(c.fx, 600);
  EXPECT_EQ(c.cx, 599.5);
  EXPECT_EQ(c.cy, 339.5);
  EXPECT_EQ(c.height, 680);

  // Asking for "aria" on 1200x680 frames without camera.json: a clear error.
  DatasetOptions opt;
  opt.format = "aria";
  EXPECT_ERROR_CONTAINS(OpenDataset(tmp / "replica", opt), "frame000000.jpg", "1200x680",
                        "512x512", "camera.json");
}

TEST(ReplicaDataset, OptionalTimestampsFileAndSingleAgentFolder) {
  TempDir tmp;
  MakeReplicaScene(tmp.path(), {});
  WriteText(tmp / "agent_0/timestamps.txt", "10.0\n10.5\n11.25\n");
  const auto ds = OpenDataset(tmp / "agent_0");  // an agent folder on its own
  ASSERT_EQ(ds->agents.size(), 1u);
  EXPECT_EQ(ds->agents[0]->name(), "agent_0");
  EXPECT_DOUBLE_EQ(ds->agents[0]->Timestamp(2), 11.25);
  EXPECT_EQ(ds->agents[0]->Camera().fx, 20);  // camera.json of the scene folder above
}

TEST(ReplicaDatasetErrors, MissingFolder) {
  TempDir tmp;
  EXPECT_ERROR_CONTAINS(OpenDataset(tmp / "no_such_scene"), "no_such_scene", "not found");
  fs::create_directories(tmp.path() / "empty");
  EXPECT_ERROR_CONTAINS(OpenDataset(tmp / "empty"), "empty", "cannot tell the dataset format");
  DatasetOptions opt;
  opt.format = "replica";
  EXPECT_ERROR_CONTAINS(OpenDataset(tmp / "empty", opt), "empty", "no agent folders");
}

TEST(ReplicaDatasetErrors, FrameCountsDisagree) {
  TempDir tmp;
  MakeReplicaScene(tmp.path(), {});
  fs::remove(tmp.path() / "agent_1/results/depth000002.png");
  EXPECT_ERROR_CONTAINS(OpenDataset(tmp.path().string()), "agent_1/results", "3 RGB frames",
                        "2 depth maps");
}

TEST(ReplicaDatasetErrors, FewerPosesThanFrames) {
  TempDir tmp;
  ReplicaSpec spec;
  spec.poses = 2;
  MakeReplicaScene(tmp.path(), spec);
  EXPECT_ERROR_CONTAINS(OpenDataset(tmp.path().string()), "agent_0/traj.txt", "2 poses",
                        "3 frames");
}

TEST(ReplicaDatasetErrors, MalformedPoseLineNamesFileAndLine) {
  TempDir tmp;
  MakeReplicaScene(tmp.path(), {});
  std::string traj = PoseLine(AgentPose(0, 0)) + "1 0 0 0 0 1 0 0 0 0 1\n" +
                     PoseLine(AgentPose(0, 2));
  WriteText(tmp / "agent_0/traj.txt", traj);
  EXPECT_ERROR_CONTAINS(OpenDataset(tmp.path().string()), "agent_0/traj.txt:2", "16 numbers",
                        "got 11");
  traj = PoseLine(AgentPose(0, 0)) + PoseLine(AgentPose(0, 1)) +
         "2 0 0 0 0 1 0 0 0 0 1 0 0 0 0 1\n";
  WriteText(tmp / "agent_0/traj.txt", traj);
  EXPECT_ERROR_CONTAINS(OpenDataset(tmp.path().string()), "agent_0/traj.txt:3", "rotation");
}

TEST(ReplicaDatasetErrors, TruncatedJpegAndEightBitDepthNameTheFile) {
  TempDir tmp;
  MakeReplicaScene(tmp.path(), {});
  const fs::path jpg = tmp.path() / "agent_0/results/frame000001.jpg";
  testing::TruncateFile(jpg.string(), fs::file_size(jpg) / 2);
  cv::imwrite(tmp / "agent_0/results/depth000002.png", cv::Mat(12, 16, CV_8UC1, cv::Scalar(3)));
  const auto ds = OpenDataset(tmp.path().string());
  const AgentSequence& a = ds->Agent("agent_0");
  EXPECT_NO_THROW(a.ReadRgb(0));
  EXPECT_ERROR_CONTAINS(a.ReadRgb(1), "frame000001.jpg", "truncated");
  EXPECT_ERROR_CONTAINS(a.ReadDepth(2), "depth000002.png", "8-bit 1-channel");
  EXPECT_ERROR_CONTAINS(a.ReadRgb(3), "agent_0", "frame 3", "out of range");
  EXPECT_ERROR_CONTAINS(ds->Agent("agent_7"), "agent_7", "agent_0, agent_1");
}

// Frames are matched to poses and timestamps by the number in their file
// name: a gap (missing frames) must not shift later frames onto other poses.
TEST(ReplicaDataset, GapsInTheFrameNumbersKeepEachFramesOwnPose) {
  for (const int missing : {0, 2, 4}) {
    TempDir tmp;
    ReplicaSpec spec;
    spec.frames = 6;
    spec.poses = 6;
    MakeReplicaScene(tmp.path(), spec);
    std::string times;
    for (int i = 0; i < 6; ++i) times += FormatDouble(100.0 + i) + "\n";
    WriteText(tmp / "agent_1/timestamps.txt", times);
    for (const char* kind : {"frame%06d.jpg", "depth%06d.png"}) {
      char name[64];
      std::snprintf(name, sizeof(name), kind, missing);
      fs::remove(tmp.path() / "agent_1/results" / name);
    }
    const auto ds = OpenDataset(tmp.path().string());
    const AgentSequence& a = ds->Agent("agent_1");
    ASSERT_EQ(a.NumFrames(), 5);
    int k = 0;
    for (int number = 0; number < 6; ++number) {
      if (number == missing) continue;
      char name[64];
      std::snprintf(name, sizeof(name), "frame%06d.jpg", number);
      EXPECT_TRUE(EndsWith(a.FrameSource(k), name)) << a.FrameSource(k);
      ExpectPoseNear(*a.GroundTruthWorldFromCam(k), AgentPose(1, number));
      EXPECT_DOUBLE_EQ(a.Timestamp(k), 100.0 + number);
      ++k;
    }
    // Without timestamps.txt: the frame number over the rate.
    EXPECT_DOUBLE_EQ(ds->Agent("agent_0").Timestamp(5), 5.0 / 30.0);
  }
}

TEST(ReplicaDatasetErrors, FrameNumberBeyondThePoses) {
  TempDir tmp;
  ReplicaSpec spec;
  spec.frames = 3;
  spec.poses = 3;
  MakeReplicaScene(tmp.path(), spec);
  fs::rename(tmp.path() / "agent_0/results/frame000002.jpg", tmp.path() / "agent_0/results/frame000007.jpg");
  fs::rename(tmp.path() / "agent_0/results/depth000002.png", tmp.path() / "agent_0/results/depth000007.png");
  EXPECT_ERROR_CONTAINS(OpenDataset(tmp.path().string()), "agent_0/traj.txt", "3 poses",
                        "numbered up to 7");
}

// An agent folder whose results/ cannot be read fails the dataset, naming the
// agent; with skip_bad_agents it is left out, and listed.
TEST(ReplicaDatasetErrors, BadAgentFolderIsNamedOrSkippedLoudly) {
  struct Case {
    std::string name;
    std::function<void(const fs::path&)> damage;
    std::string expect;
  };
  const std::vector<Case> cases = {
      {"results is a file",
       [](const fs::path& agent) {
         fs::remove_all(agent / "results");
         WriteText((agent / "results").string(), "not a folder\n");
       },
       "results is not a folder"},
      {"results is empty", [](const fs::path& agent) {
         fs::remove_all(agent / "results");
         fs::create_directories(agent / "results");
       }, "no RGB frames"},
      {"traj.txt is a FIFO", [](const fs::path& agent) {
         fs::remove(agent / "traj.txt");
         ASSERT_EQ(::mkfifo((agent / "traj.txt").c_str(), 0600), 0);
       }, "not a regular file"},
  };
  for (const Case& c : cases) {
    TempDir tmp;
    ReplicaSpec spec;
    spec.agents = {"agent_0", "agent_1", "agent_2"};
    MakeReplicaScene(tmp.path(), spec);
    c.damage(tmp.path() / "agent_1");
    EXPECT_ERROR_CONTAINS(OpenDataset(tmp.path().string()), "agent_1", c.expect, "--skip-bad-agents");
    DatasetOptions opt;
    opt.skip_bad_agents = true;
    const auto ds = OpenDataset(tmp.path().string(), opt);
    ASSERT_EQ(ds->agents.size(), 2u) << c.name;
    EXPECT_EQ(ds->agents[0]->name(), "agent_0");
    EXPECT_EQ(ds->agents[1]->name(), "agent_2");
    ASSERT_EQ(ds->skipped_agents.size(), 1u);
    EXPECT_NE(ds->skipped_agents[0].find("agent_1"), std::string::npos);
    EXPECT_NE(ds->skipped_agents[0].find(c.expect), std::string::npos) << ds->skipped_agents[0];
  }
}

// --- TUM RGB-D ---------------------------------------------------------------

void MakeTumFolder(const fs::path& dir, bool groundtruth) {
  fs::create_directories(dir / "rgb");
  fs::create_directories(dir / "depth");
  std::string rgb = "# color images\n# file: 'x.bag'\n# timestamp filename\n";
  std::string depth = "# depth maps\n# timestamp filename\n";
  const double t0 = 1305031102.175304;
  for (int i = 0; i < 4; ++i) {
    const double t = t0 + i / 30.0;
    const std::string name = StrCat(FormatDouble(t));
    WriteRgbImage((dir / "rgb" / (name + ".png")).string(), PatternImage(640, 480, i));
    rgb += name + " rgb/" + name + ".png\n";
    // Depth 5 ms after each RGB frame, except frame 2 whose depth is 50 ms off.
    const double td = t + (i == 2 ? 0.05 : 0.005);
    const std::string dname = FormatDouble(td);
    cv::imwrite((dir / "depth" / (dname + ".png")).string(),
                cv::Mat(480, 640, CV_16UC1, cv::Scalar(5000 * (i + 1))));
    depth += dname + " depth/" + dname + ".png\n";
  }
  WriteText((dir / "rgb.txt").string(), rgb);
  WriteText((dir / "depth.txt").string(), depth);
  if (groundtruth) {
    Trajectory gt;
    for (int i = 0; i < 40; ++i) gt.push_back({t0 - 0.003 + i / 100.0, AgentPose(0, i)});
    WriteTumTrajectory((dir / "groundtruth.txt").string(), gt);
  }
}

TEST(TumDataset, AssociatesByNearestTimestamp) {
  TempDir tmp;
  MakeTumFolder(tmp.path() / "rgbd_dataset_freiburg1_xyz", true);
  const auto ds = OpenDataset(tmp / "rgbd_dataset_freiburg1_xyz");
  EXPECT_EQ(ds->format, "tum");
  ASSERT_EQ(ds->agents.size(), 1u);
  const AgentSequence& a = *ds->agents[0];
  EXPECT_EQ(a.name(), "rgbd_dataset_freiburg1_xyz");
  ASSERT_EQ(a.NumFrames(), 3);  // RGB frame 2 has no depth within 20 ms
  EXPECT_DOUBLE_EQ(a.Timestamp(2), 1305031102.175304 + 3 / 30.0);
  EXPECT_TRUE(a.HasDepth());
  EXPECT_FLOAT_EQ(a.ReadDepth(2).at(5, 5), 4.0f);  // 20000 / 5000
  EXPECT_FLOAT_EQ(a.ReadDepth(1).at(5, 5), 2.0f);
  EXPECT_EQ(a.ReadRgb(0).width, 640);
  const PinholeCamera c = a.Camera();
  EXPECT_DOUBLE_EQ(c.fx, 517.3);
  EXPECT_DOUBLE_EQ(c.cy, 255.3);
  ASSERT_TRUE(a.HasGroundTruth());
  // RGB frame 1 at t0 + 33.3 ms: nearest GT sample is t0 - 3 ms + 40 ms (i = 4, 3.7 ms away).
  ExpectPoseNear(*a.GroundTruthWorldFromCam(1), AgentPose(0, 4));
  ExpectPoseNear(*a.GroundTruthWorldFromCam(0), AgentPose(0, 0));
}

TEST(TumDataset, NoGroundTruthIsNotAnError) {
  TempDir tmp;
  MakeTumFolder(tmp.path() / "seq", false);
  const auto ds = OpenDataset(tmp / "seq");
  EXPECT_FALSE(ds->agents[0]->HasGroundTruth());
  EXPECT_FALSE(ds->agents[0]->GroundTruthWorldFromCam(0).has_value());
}

TEST(TumDataset, ToleranceAndCameraJson) {
  TempDir tmp;
  MakeTumFolder(tmp.path() / "seq", true);
  WriteCameraJson(tmp / "seq/camera.json", PinholeCamera(500, 500, 319.5, 239.5, 640, 480), 1000);
  DatasetOptions opt;
  opt.tum_max_time_difference = 0.06;
  const auto ds = OpenDataset(tmp / "seq", opt);
  ASSERT_EQ(ds->agents[0]->NumFrames(), 4);
  EXPECT_EQ(ds->agents[0]->Camera().fx, 500);
  EXPECT_FLOAT_EQ(ds->agents[0]->ReadDepth(0).at(0, 0), 5.0f);  // 5000 / 1000
}

TEST(TumDatasetErrors, MissingListedFileAndMalformedLine) {
  TempDir tmp;
  MakeTumFolder(tmp.path() / "seq", true);
  fs::remove_all(tmp.path() / "seq/depth");
  EXPECT_ERROR_CONTAINS(OpenDataset(tmp / "seq"), "depth.txt:3", "not found");
  WriteText(tmp / "seq/depth.txt", "1305031102.17 depth/a.png extra\n");
  EXPECT_ERROR_CONTAINS(OpenDataset(tmp / "seq"), "depth.txt:1", "timestamp filename");
}

// Equal timestamps would give several frames one pose and one depth map.
TEST(TumDatasetErrors, RepeatedTimestampsAreAnError) {
  TempDir tmp;
  MakeTumFolder(tmp.path() / "seq", true);
  std::string rgb;
  for (int i = 0; i < 4; ++i) {
    const std::string name = FormatDouble(1305031102.175304 + i / 30.0);
    rgb += "1305031102.2 rgb/" + name + ".png\n";
  }
  WriteText(tmp / "seq/rgb.txt", rgb);
  EXPECT_ERROR_CONTAINS(OpenDataset(tmp / "seq"), "rgb.txt", "3 of its 4 lines", "lines 1 and 2");
  MakeTumFolder(tmp.path() / "seq2", true);
  std::string depth = ReadFileText(tmp / "seq2/depth.txt");
  const std::string td = FormatDouble(1305031102.175304 + 0.005);
  depth += td + " depth/" + td + ".png\n";
  WriteText(tmp / "seq2/depth.txt", depth);
  EXPECT_ERROR_CONTAINS(OpenDataset(tmp / "seq2"), "depth.txt", "1 of its 5 lines");
}

// --- Image folder --------------------------------------------------------------

TEST(ImageFolderDataset, SortedImagesWithStrideAndFovCamera) {
  TempDir tmp;
  const fs::path dir = tmp.path() / "walk";
  fs::create_directories(dir);
  for (int i = 0; i < 5; ++i)
    WriteRgbImage((dir / StrCat("img_", 4 - i, i % 2 ? ".png" : ".jpg")).string(),
                  PatternImage(32, 24, 4 - i));
  WriteText((dir / "notes.txt").string(), "not an image");
  DatasetOptions opt;
  opt.stride = 2;
  opt.fps = 10;
  const auto ds = OpenDataset(dir.string(), opt);
  EXPECT_EQ(ds->format, "images");
  const AgentSequence& a = *ds->agents[0];
  EXPECT_EQ(a.name(), "walk");
  ASSERT_EQ(a.NumFrames(), 3);  // img_0, img_2, img_4
  EXPECT_TRUE(EndsWith(a.FrameSource(1), "img_2.jpg"));
  EXPECT_DOUBLE_EQ(a.Timestamp(2), 0.4);
  EXPECT_FALSE(a.HasDepth());
  EXPECT_FALSE(a.HasGroundTruth());
  EXPECT_ERROR_CONTAINS(a.ReadDepth(0), "walk", "no depth");
  const PinholeCamera c = a.Camera();
  EXPECT_NEAR(c.fx, 16.0 / std::tan(30.0 * std::numbers::pi / 180.0), 1e-9);
  EXPECT_DOUBLE_EQ(c.cx, 15.5);
  EXPECT_NEAR(a.ReadRgb(2).at(0, 0, 2), PatternImage(32, 24, 4).at(0, 0, 2), 12);  // JPEG
}

TEST(ImageFolderDataset, ImagesOfAnotherSizeAreAnError) {
  TempDir tmp;
  WriteRgbImage(tmp / "a.png", PatternImage(32, 24, 0));
  WriteRgbImage(tmp / "b.png", PatternImage(30, 24, 0));
  const auto ds = OpenDataset(tmp.path().string());
  EXPECT_ERROR_CONTAINS(ds->agents[0]->ReadRgb(1), "b.png", "30x24", "32x24");
}

// --- Video ----------------------------------------------------------------------

// Writes `frames` frames of MJPG into an AVI at 25 fps.
void WriteVideo(const std::string& path, int frames, int width = 64, int height = 48) {
  cv::VideoWriter writer(path, cv::VideoWriter::fourcc('M', 'J', 'P', 'G'), 25.0,
                         cv::Size(width, height));
  ASSERT_TRUE(writer.isOpened()) << path;
  for (int i = 0; i < frames; ++i) {
    cv::Mat bgr;
    cv::cvtColor(ToCvMat(PatternImage(width, height, i)), bgr, cv::COLOR_RGB2BGR);
    writer.write(bgr);
  }
}

double MeanAbsDiff(const RgbImage& a, const RgbImage& b) {
  double s = 0;
  for (std::size_t i = 0; i < a.data.size(); ++i) s += std::abs(a.data[i] - b.data[i]);
  return s / a.data.size();
}

TEST(VideoDataset, DecodesFramesInAnyOrder) {
  TempDir tmp;
  WriteVideo(tmp / "agent_a.avi", 6);
  const auto ds = OpenDataset(tmp / "agent_a.avi");
  EXPECT_EQ(ds->format, "video");
  const AgentSequence& a = *ds->agents[0];
  EXPECT_EQ(a.name(), "agent_a");
  ASSERT_EQ(a.NumFrames(), 6);
  EXPECT_DOUBLE_EQ(a.Timestamp(5), 5 / 25.0);  // the container's rate
  EXPECT_EQ(a.Camera().width, 64);
  EXPECT_FALSE(a.HasDepth());
  for (int i : {0, 1, 4, 2, 5, 3}) {
    const RgbImage img = a.ReadRgb(i);
    ASSERT_EQ(img.width, 64);
    EXPECT_LT(MeanAbsDiff(img, PatternImage(64, 48, i)), 6.0) << "frame " << i;
    // Blue encodes the frame index (40 apart): the right frame came back.
    EXPECT_NEAR(img.at(30, 20, 2), PatternImage(64, 48, i).at(30, 20, 2), 12) << "frame " << i;
  }
  EXPECT_TRUE(EndsWith(a.FrameSource(3), "agent_a.avi frame 3"));
}

TEST(VideoDataset, StrideAndFolderOfVideos) {
  TempDir tmp;
  WriteVideo(tmp / "b.avi", 5);
  WriteVideo(tmp / "a.avi", 4);
  DatasetOptions opt;
  opt.stride = 2;
  const auto ds = OpenDataset(tmp.path().string(), opt);
  EXPECT_EQ(ds->format, "video");
  ASSERT_EQ(ds->agents.size(), 2u);
  EXPECT_EQ(ds->agents[0]->name(), "a");
  EXPECT_EQ(ds->agents[0]->NumFrames(), 2);  // 0, 2
  EXPECT_EQ(ds->agents[1]->NumFrames(), 3);  // 0, 2, 4
  EXPECT_DOUBLE_EQ(ds->agents[1]->Timestamp(2), 4 / 25.0);
  EXPECT_NEAR(ds->agents[1]->ReadRgb(2).at(30, 20, 2), PatternImage(64, 48, 4).at(30, 20, 2), 12);
  EXPECT_ERROR_CONTAINS(ds->agents[1]->ReadRgb(3), "b.avi", "frame 3", "past the end");
}

TEST(VideoDatasetErrors, CannotOpen) {
  TempDir tmp;
  WriteText(tmp / "broken.mp4", "this is not a video");
  EXPECT_ERROR_CONTAINS(OpenDataset(tmp / "broken.mp4"), "broken.mp4", "cannot open video");
  EXPECT_ERROR_CONTAINS(OpenDataset(tmp / "missing.mp4"), "missing.mp4", "not found");
  WriteText(tmp / "clip.txt", "x");
  EXPECT_ERROR_CONTAINS(OpenDataset(tmp / "clip.txt"), "clip.txt", "video extension");
}

TEST(VideoDatasetErrors, ReadingPastTheEndNamesFileAndIndex) {
  TempDir tmp;
  WriteVideo(tmp / "v.avi", 3);
  const auto ds = OpenDataset(tmp / "v.avi");
  EXPECT_ERROR_CONTAINS(ds->agents[0]->ReadRgb(3), "v.avi", "frame 3", "past the end");
  EXPECT_ERROR_CONTAINS(ds->agents[0]->ReadRgb(-1), "v.avi", "frame -1");
}

TEST(VideoDatasetErrors, VideoThatEndsEarlyReportsWhatDecodes) {
  TempDir tmp;
  const std::string path = tmp / "cut.avi";
  // Frames large enough that the frame data, not the AVI header, fills the file.
  WriteVideo(path, 10, 320, 240);
  int container = 0;
  {
    cv::VideoCapture cap(path, cv::CAP_FFMPEG);
    container = static_cast<int>(cap.get(cv::CAP_PROP_FRAME_COUNT));
  }
  ASSERT_EQ(container, 10);
  // Cut the file in the middle of the frame data: the header still says 10.
  const std::size_t size = fs::file_size(path);
  testing::TruncateFile(path, size * 60 / 100);
  const auto ds = OpenDataset(path);
  const AgentSequence& a = *ds->agents[0];
  EXPECT_GT(a.NumFrames(), 2) << "file of " << size << " bytes cut to 60%";
  EXPECT_LT(a.NumFrames(), 10);
  for (int i = 0; i < a.NumFrames(); ++i)
    EXPECT_LT(MeanAbsDiff(a.ReadRgb(i), PatternImage(320, 240, i)), 6.0) << "frame " << i;
  EXPECT_ERROR_CONTAINS(a.ReadRgb(a.NumFrames()), "cut.avi", StrCat("frame ", a.NumFrames()),
                        "past the end");
}

// A ScanNet export in miniature: colour 80x60 with its own intrinsics (the
// principal point 4 px off centre), depth 40x30, a frame without a pose.
// The colour is a linear function of the ray direction, so the colour the
// reader resamples into the depth camera is known at every depth pixel.
std::string WriteScanNetScene(const TempDir& tmp, const std::string& name) {
  const std::string dir = tmp / name;
  const PinholeCamera depth_cam(30, 30, 19.5, 14.5, 40, 30), color_cam(60, 60, 43.5, 29.5, 80, 60);
  auto matrix = [](const Eigen::Matrix4d& m) {
    std::string t;
    for (int r = 0; r < 4; ++r)
      t += StrCat(FormatDouble(m(r, 0)), " ", FormatDouble(m(r, 1)), " ", FormatDouble(m(r, 2)), " ",
                  FormatDouble(m(r, 3)), "\n");
    return t;
  };
  auto intrinsic = [&](const PinholeCamera& c) {
    Eigen::Matrix4d K = Eigen::Matrix4d::Identity();
    K(0, 0) = c.fx;
    K(1, 1) = c.fy;
    K(0, 2) = c.cx;
    K(1, 2) = c.cy;
    return matrix(K);
  };
  WriteText(dir + "/intrinsic/intrinsic_color.txt", intrinsic(color_cam));
  WriteText(dir + "/intrinsic/intrinsic_depth.txt", intrinsic(depth_cam));
  for (int i = 0; i < 3; ++i) {
    RgbImage rgb(color_cam.width, color_cam.height, 3);
    for (int v = 0; v < rgb.height; ++v)
      for (int u = 0; u < rgb.width; ++u) {
        const double x = (u - color_cam.cx) / color_cam.fx, y = (v - color_cam.cy) / color_cam.fy;
        rgb.at(u, v, 0) = static_cast<std::uint8_t>(std::lround(128 + 100 * x));
        rgb.at(u, v, 1) = static_cast<std::uint8_t>(std::lround(128 + 100 * y));
        rgb.at(u, v, 2) = static_cast<std::uint8_t>(40 * i);
      }
    fs::create_directories(dir + "/color");
    WriteRgbImage(StrCat(dir, "/color/", i, ".png"), rgb);
    fs::create_directories(dir + "/depth");
    WriteDepthPng(StrCat(dir, "/depth/", i, ".png"), DepthImage(40, 30, 1, 1.5f + 0.25f * i), 1000.0);
    if (i == 1)
      WriteText(StrCat(dir, "/pose/", i, ".txt"), "-inf -inf -inf -inf\n-inf -inf -inf -inf\n"
                                                  "-inf -inf -inf -inf\n-inf -inf -inf -inf\n");
    else
      WriteText(StrCat(dir, "/pose/", i, ".txt"), matrix(AgentPose(0, i).ToMatrix4()));
  }
  return dir;
}

TEST(ScanNetDataset, ColourIntoTheDepthCameraPosesAndDepth) {
  TempDir tmp;
  const std::string dir = WriteScanNetScene(tmp, "scene0000_00");
  const auto d = OpenDataset(dir);  // auto-detected by its four folders
  ASSERT_EQ(d->agents.size(), 1u);
  const AgentSequence& a = *d->agents[0];
  EXPECT_EQ(a.name(), "scene0000_00");
  ASSERT_EQ(a.NumFrames(), 3);
  EXPECT_EQ(a.Camera().width, 40);
  EXPECT_DOUBLE_EQ(a.Camera().fx, 30);
  EXPECT_DOUBLE_EQ(a.Camera().cx, 19.5);
  EXPECT_TRUE(a.HasDepth());
  EXPECT_TRUE(a.HasGroundTruth());
  EXPECT_NEAR(a.Timestamp(2), 2.0 / 30, 1e-12);
  ASSERT_TRUE(a.GroundTruthWorldFromCam(0).has_value());
  EXPECT_LT((a.GroundTruthWorldFromCam(2)->translation - AgentPose(0, 2).translation).norm(), 1e-9);
  EXPECT_FALSE(a.GroundTruthWorldFromCam(1).has_value());  // -inf: no pose
  EXPECT_NEAR(a.ReadDepth(2).at(7, 9), 2.0f, 1e-3);
  const RgbImage rgb = a.ReadRgb(1);
  ASSERT_EQ(rgb.width, 40);
  ASSERT_EQ(rgb.height, 30);
  const PinholeCamera& c = a.Camera();
  for (int v = 3; v < 27; v += 4)
    for (int u = 3; u < 37; u += 4) {
      const double x = (u - c.cx) / c.fx, y = (v - c.cy) / c.fy;
      EXPECT_NEAR(rgb.at(u, v, 0), 128 + 100 * x, 2.0) << u << "," << v;
      EXPECT_NEAR(rgb.at(u, v, 1), 128 + 100 * y, 2.0) << u << "," << v;
      EXPECT_EQ(rgb.at(u, v, 2), 40);
    }
  DatasetOptions every_other;
  every_other.stride = 2;
  every_other.format = "scannet";
  EXPECT_EQ(OpenDataset(dir, every_other)->agents[0]->NumFrames(), 2);
}

TEST(ScanNetDatasetErrors, NameTheFileAndTheProblem) {
  TempDir tmp;
  {
    const std::string dir = WriteScanNetScene(tmp, "no_intrinsic");
    fs::remove(dir + "/intrinsic/intrinsic_depth.txt");
    EXPECT_ERROR_CONTAINS(OpenDataset(dir), "intrinsic_depth.txt");
  }
  {
    const std::string dir = WriteScanNetScene(tmp, "short_pose");
    WriteText(dir + "/pose/2.txt", "1 0 0 0\n0 1 0 0\n0 0 1 0\n0 0 0\n");
    EXPECT_ERROR_CONTAINS(OpenDataset(dir), "pose/2.txt", "16 numbers", "got 15");
  }
  {
    const std::string dir = WriteScanNetScene(tmp, "not_a_rotation");
    WriteText(dir + "/pose/0.txt", "2 0 0 0\n0 1 0 0\n0 0 1 0\n0 0 0 1\n");
    EXPECT_ERROR_CONTAINS(OpenDataset(dir), "pose/0.txt", "not a rotation");
  }
  {
    const std::string dir = WriteScanNetScene(tmp, "no_depth");
    fs::remove(dir + "/depth/2.png");
    EXPECT_ERROR_CONTAINS(OpenDataset(dir), "depth/2.png", "colour frame");
  }
  {
    const std::string dir = WriteScanNetScene(tmp, "bad_number");
    WriteText(dir + "/pose/0.txt", "1 0 0 x\n0 1 0 0\n0 0 1 0\n0 0 0 1\n");
    EXPECT_ERROR_CONTAINS(OpenDataset(dir), "pose/0.txt", "x");
  }
}

TEST(DatasetOptions, CheckNamesTheField) {
  DatasetOptions o;
  o.stride = 0;
  EXPECT_ERROR_CONTAINS(o.Check(), "stride");
  o = {};
  o.format = "kitti";
  EXPECT_ERROR_CONTAINS(o.Check(), "format", "kitti");
  o = {};
  o.default_hfov_deg = 200;
  EXPECT_ERROR_CONTAINS(o.Check(), "default_hfov_deg");
  o = {};
  o.tum_max_time_difference = 0;
  EXPECT_ERROR_CONTAINS(o.Check(), "tum_max_time_difference");
}

}  // namespace
}  // namespace magist3r
