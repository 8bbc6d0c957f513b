// The ScanNet++ and Aria Synthetic Environments readers on tiny scenes
// written in those layouts from a generated box room
// (testing/dataset_fixtures): frames, cameras, depth and ground truth come
// back as the generator made them, and bad files are named.
#include <cmath>
#include <filesystem>
#include <fstream>

#include <functional>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "io_test_util.h"
#include "magist3r/io/dataset.h"
#include "magist3r/io/dataset_formats.h"
#include "magist3r/testing/dataset_fixtures.h"
#include "magist3r/testing/testing_scene.h"
#include "magist3r/util/check.h"

namespace fs = std::filesystem;

namespace magist3r {
namespace {

using ::testing::HasSubstr;

std::string ErrorOf(const std::function<void()>& f) {
  try {
    f();
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

double PoseError(const Rigid3d& a, const Rigid3d& b) {
  return (a.translation - b.translation).norm() + a.rotation.angularDistance(b.rotation);
}

std::unique_ptr<AgentSequence> Room(int w, int h, double hfov_deg, int frames) {
  magist3r::testing::BoxRoomOptions o;
  o.width = w;
  o.height = h;
  o.hfov_deg = hfov_deg;
  o.num_frames = frames;
  return magist3r::testing::MakeBoxRoomSequence(o);
}

TEST(ScanNetPPDataset, TheIphoneLayoutReadsBackAsGenerated) {
  magist3r::testing::TempDir tmp;
  const auto room = Room(160, 120, 90, 6);
  const std::string scene = tmp / "0a5c013435";
  magist3r::testing::WriteScanNetPPScene(*room, scene, 80);
  for (const std::string& path : {scene, scene + "/iphone"}) {
    auto d = OpenDataset(path);
    ASSERT_EQ(d->agents.size(), 1u);
    const AgentSequence& s = *d->agents[0];
    EXPECT_EQ(s.name(), "0a5c013435");
    ASSERT_EQ(s.NumFrames(), 6);
    // The depth camera: the colour intrinsic times 80 / 160, as the toolkit scales it.
    const PinholeCamera c = room->Camera(), k = s.Camera();
    EXPECT_EQ(k.width, 80);
    EXPECT_EQ(k.height, 60);
    EXPECT_NEAR(k.fx, c.fx / 2, 1e-9);
    EXPECT_NEAR(k.cx, c.cx / 2, 1e-9);
    ASSERT_TRUE(s.HasDepth() && s.HasGroundTruth());
    for (int f = 0; f < 6; f += 5) {
      EXPECT_LT(PoseError(*s.GroundTruthWorldFromCam(f), *room->GroundTruthWorldFromCam(f)), 1e-9);
      EXPECT_NEAR(s.Timestamp(f), room->Timestamp(f), 1e-9);
      const DepthImage depth = s.ReadDepth(f), truth = room->ReadDepth(f);
      const RgbImage rgb = s.ReadRgb(f), colour = room->ReadRgb(f);
      ASSERT_EQ(rgb.width, 80);
      double depth_error = 0, colour_error = 0;
      int n = 0;
      for (int v = 2; v < 58; ++v)
        for (int u = 2; u < 78; ++u) {
          const Eigen::Vector2d px = c.Project(k.Ray(Eigen::Vector2d(u, v)));
          const int x = static_cast<int>(std::lround(px.x())), y = static_cast<int>(std::lround(px.y()));
          depth_error = std::max(depth_error, static_cast<double>(std::abs(depth.at(u, v) - truth.at(x, y))));
          // The colour averaged over the source pixels the depth pixel
          // covers (the reader area-averages before it resamples).
          for (int ch = 0; ch < 3; ++ch) {
            const double expected = 0.25 * (colour.at(2 * u, 2 * v, ch) + colour.at(2 * u + 1, 2 * v, ch) +
                                            colour.at(2 * u, 2 * v + 1, ch) + colour.at(2 * u + 1, 2 * v + 1, ch));
            colour_error += std::abs(rgb.at(u, v, ch) - expected);
          }
          ++n;
        }
      EXPECT_LT(depth_error, 0.0006) << "frame " << f;  // millimetre PNG
      // Measured 10.4 (the box room's texture changes by 14 a pixel; the same
      // comparison one source pixel off reads 11-17).
      EXPECT_LT(colour_error / (3 * n), 12.0) << "frame " << f;
    }
  }
  DatasetOptions every_other;
  every_other.stride = 2;
  EXPECT_EQ(OpenDataset(scene, every_other)->agents[0]->NumFrames(), 3);
}

TEST(ScanNetPPDatasetErrors, NameTheFileAndTheProblem) {
  magist3r::testing::TempDir tmp;
  const auto room = Room(64, 48, 90, 3);
  auto write = [&](const std::string& name) {
    const std::string scene = tmp / name;
    magist3r::testing::WriteScanNetPPScene(*room, scene, 32);
    return scene;
  };
  {
    const std::string scene = write("no_depth");
    fs::remove(scene + "/iphone/depth/frame_000001.png");
    EXPECT_THAT(ErrorOf([&] { OpenDataset(scene); }), HasSubstr("frame_000001.png"));
  }
  {
    const std::string scene = write("bad_json");
    std::ofstream(scene + "/iphone/pose_intrinsic_imu.json") << "{\"frame_000000\": [";
    EXPECT_THAT(ErrorOf([&] { OpenDataset(scene); }), HasSubstr("pose_intrinsic_imu.json: not valid JSON"));
  }
  {
    const std::string scene = write("short_pose");
    std::ofstream(scene + "/iphone/pose_intrinsic_imu.json")
        << "{\"frame_000000\": {\"intrinsic\": [[50, 0, 31.5], [0, 50, 23.5], [0, 0, 1]], "
           "\"aligned_pose\": [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1]]}}";
    EXPECT_THAT(ErrorOf([&] { OpenDataset(scene); }), HasSubstr("frame_000000.aligned_pose: expected a 4x4 matrix (4 rows)"));
  }
  {
    // A frame without an entry has no ground truth; the others keep theirs.
    const std::string scene = write("missing_entry");
    std::ifstream in(scene + "/iphone/pose_intrinsic_imu.json");
    nlohmann::json meta = nlohmann::json::parse(in);
    meta.erase("frame_000002");
    std::ofstream(scene + "/iphone/pose_intrinsic_imu.json") << meta.dump();
    auto d = OpenDataset(scene);
    EXPECT_TRUE(d->agents[0]->GroundTruthWorldFromCam(1).has_value());
    EXPECT_FALSE(d->agents[0]->GroundTruthWorldFromCam(2).has_value());
  }
}

TEST(AseDataset, FisheyeFramesRectifyBackToTheGeneratedPinholeFrames) {
  magist3r::testing::TempDir tmp;
  // The box room seen by the rectified camera of 128 px (f = 297.6 * 128 / 512).
  const PinholeCamera target = AseRectifiedCamera(128);
  const double hfov = 2 * std::atan(64.0 / target.fx) * 180 / M_PI;
  const auto room = Room(128, 128, hfov, 4);
  ASSERT_NEAR(room->Camera().fx, target.fx, 1e-9);
  ASSERT_NEAR(room->Camera().cx, target.cx, 1e-9);
  const std::string scene = tmp / "ase_17";
  magist3r::testing::WriteAseScene(*room, scene);
  DatasetOptions o;
  o.ase_size = 128;
  auto d = OpenDataset(scene, o);
  ASSERT_EQ(d->agents.size(), 1u);
  const AgentSequence& s = *d->agents[0];
  EXPECT_EQ(s.name(), "ase_17");
  ASSERT_EQ(s.NumFrames(), 4);
  EXPECT_NEAR(s.Camera().fx, target.fx, 1e-9);
  ASSERT_TRUE(s.HasDepth() && s.HasGroundTruth());
  for (int f = 0; f < 4; f += 3) {
    // world_from_device * device_from_camera * the upright turn gives back the pose.
    EXPECT_LT(PoseError(*s.GroundTruthWorldFromCam(f), *room->GroundTruthWorldFromCam(f)), 1e-6) << f;
    EXPECT_NEAR(s.Timestamp(f), room->Timestamp(f), 1e-6);
    const DepthImage depth = s.ReadDepth(f), truth = room->ReadDepth(f);
    const RgbImage rgb = s.ReadRgb(f), colour = room->ReadRgb(f);
    int valid = 0, near = 0;
    double colour_error = 0;
    for (int v = 0; v < 128; ++v)
      for (int u = 0; u < 128; ++u) {
        if (!(depth.at(u, v) > 0) || !(truth.at(u, v) > 0)) continue;
        ++valid;
        near += std::abs(depth.at(u, v) - truth.at(u, v)) < 0.002 + 0.01 * truth.at(u, v);
        for (int ch = 0; ch < 3; ++ch) colour_error += std::abs(rgb.at(u, v, ch) - colour.at(u, v, ch));
      }
    EXPECT_GT(valid, 128 * 128 * 9 / 10) << "frame " << f;
    // Away from depth edges the z-depth comes back (millimetre PNG, nearest sampling).
    EXPECT_GT(near, valid * 95 / 100) << "frame " << f;
    EXPECT_LT(colour_error / (3.0 * valid), 12.0) << "frame " << f;
  }
}

TEST(AseDatasetErrors, NameTheFileAndTheProblem) {
  magist3r::testing::TempDir tmp;
  const PinholeCamera target = AseRectifiedCamera(64);
  const auto room = Room(64, 64, 2 * std::atan(32.0 / target.fx) * 180 / M_PI, 2);
  const std::string scene = tmp / "ase_bad";
  magist3r::testing::WriteAseScene(*room, scene);
  {
    std::ofstream(scene + "/trajectory.csv", std::ios::app) << "0,1,2,3\n";
    EXPECT_THAT(ErrorOf([&] { OpenDataset(scene); }), HasSubstr("trajectory.csv:4: expected at least 10"));
  }
  {
    std::ofstream(scene + "/trajectory.csv") << "header\n0,0,0,0,0,0,0,0,0,1\n";
    EXPECT_THAT(ErrorOf([&] { OpenDataset(scene); }), HasSubstr("1 poses, but frame 1 exists"));
  }
  fs::remove(scene + "/trajectory.csv");
  fs::remove(scene + "/depth/depth0000001.png");
  EXPECT_THAT(ErrorOf([&] { OpenDataset(scene, DatasetOptions{.format = "ase"}); }), HasSubstr("depth0000001.png"));
}

}  // namespace
}  // namespace magist3r
