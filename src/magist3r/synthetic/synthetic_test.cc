#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <map>
#include <set>
#include <string>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

#include "magist3r/io/dataset.h"
#include "magist3r/io/image_io.h"
#include "magist3r/synthetic/floor_grid.h"
#include "magist3r/synthetic/random.h"
#include "magist3r/synthetic/renderer.h"
#include "magist3r/synthetic/scene.h"
#include "magist3r/synthetic/simulate.h"
#include "magist3r/synthetic/texture.h"
#include "magist3r/synthetic/trajectory.h"
#include "magist3r/util/check.h"

namespace magist3r::synthetic {
namespace {

namespace fs = std::filesystem;

fs::path TempDir(const std::string& name) {
  const fs::path p = fs::temp_directory_path() /
                     ("magist3r_synthetic_test_" + std::to_string(::getpid()) + "_" + name);
  fs::remove_all(p);
  return p;
}

std::string ReadBytes(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

// Every file under `dir` (relative path -> bytes).
std::map<std::string, std::string> Snapshot(const fs::path& dir) {
  std::map<std::string, std::string> out;
  for (const auto& e : fs::recursive_directory_iterator(dir))
    if (e.is_regular_file()) out[fs::relative(e.path(), dir).string()] = ReadBytes(e.path());
  return out;
}

SimulateOptions SmallOptions() {
  SimulateOptions o;
  o.width = 160;
  o.height = 90;
  o.scene.num_rooms = 2;
  o.scene.seed = 3;
  o.trajectory.seed = 3;
  o.trajectory.num_agents = 2;
  o.trajectory.num_frames = 24;
  o.gt_frame_stride = 4;
  o.progress = false;
  return o;
}

TEST(Random, DeterministicAndInRange) {
  Rng a(42), b(42);
  for (int i = 0; i < 1000; ++i) {
    const double u = a.Uniform(2.0, 3.0);
    EXPECT_EQ(u, b.Uniform(2.0, 3.0));
    EXPECT_GE(u, 2.0);
    EXPECT_LT(u, 3.0);
    const int k = a.UniformInt(-2, 5);
    EXPECT_EQ(k, b.UniformInt(-2, 5));
    EXPECT_GE(k, -2);
    EXPECT_LE(k, 5);
  }
  // The engine's sequence is fixed by the standard: the first value of
  // mt19937_64 seeded with Mix64(0) never changes.
  EXPECT_EQ(Rng(0).Next(), std::mt19937_64(Mix64(0))());
  double sum = 0, sum2 = 0;
  Rng n(7);
  for (int i = 0; i < 20000; ++i) {
    const double x = n.Normal();
    sum += x;
    sum2 += x * x;
  }
  EXPECT_NEAR(sum / 20000, 0.0, 0.03);
  EXPECT_NEAR(sum2 / 20000, 1.0, 0.05);
}

TEST(Texture, NoiseInRangeAndMaterialsDiffer) {
  for (int i = 0; i < 200; ++i) {
    const float v = ValueNoise(Eigen::Vector3f(i * 0.37f, i * 0.11f, -i * 0.23f), 5);
    EXPECT_GE(v, 0.0f);
    EXPECT_LE(v, 1.0f);
  }
  Material tiles;
  tiles.kind = TextureKind::kTiles;
  tiles.scale = 0.3f;
  const Eigen::Vector3f n = Eigen::Vector3f::UnitZ();
  // Grout line vs tile centre.
  const Eigen::Vector3f grout = EvaluateAlbedo(tiles, Eigen::Vector3f(0.001f, 0.15f, 0), n);
  const Eigen::Vector3f tile = EvaluateAlbedo(tiles, Eigen::Vector3f(0.15f, 0.15f, 0), n);
  EXPECT_GT((grout - tile).norm(), 0.05f);
}

TEST(Scene, ApartmentsOfEverySizeAreConnected) {
  for (int rooms = 1; rooms <= 6; ++rooms) {
    SceneOptions o;
    o.num_rooms = rooms;
    o.seed = 10 + rooms;
    o.look_alike = rooms >= 2;
    const Scene s = GenerateScene(o);
    EXPECT_EQ(s.NumRooms(), rooms);
    EXPECT_GT(s.mesh.NumTriangles(), 100u);
    EXPECT_EQ(s.mesh.triangle_material.size(), s.mesh.NumTriangles());
    for (const Region& r : s.regions) EXPECT_FALSE(r.lights.empty()) << r.name;
    // Every room reachable from room 0 on the floor grid.
    const FloorGrid grid = BuildFloorGrid(s);
    TrajectoryOptions t;
    t.num_agents = rooms;
    t.num_frames = 30;
    t.overlap = 0.0;
    EXPECT_NO_THROW(GenerateTrajectories(s, t)) << rooms << " rooms";
    if (rooms >= 2) {
      int twins = 0;
      for (const Region& r : s.regions) twins += r.look_alike_of >= 0;
      EXPECT_EQ(twins, 1);
    }
  }
}

TEST(Scene, OfficeHasDesks) {
  SceneOptions o;
  o.type = "office";
  o.num_rooms = 4;
  const Scene s = GenerateScene(o);
  EXPECT_EQ(s.NumRooms(), 4);
  EXPECT_TRUE(s.doors.empty());
  int desks = 0;
  for (const Obstacle& ob : s.obstacles) desks += ob.kind == "desks";
  EXPECT_GE(desks, 2);
}

TEST(Scene, SameSeedSameSceneOtherSeedOtherScene) {
  SceneOptions o;
  o.num_rooms = 3;
  o.seed = 5;
  const Scene a = GenerateScene(o), b = GenerateScene(o);
  ASSERT_EQ(a.mesh.vertices.size(), b.mesh.vertices.size());
  for (std::size_t i = 0; i < a.mesh.vertices.size(); ++i)
    ASSERT_EQ(a.mesh.vertices[i], b.mesh.vertices[i]);
  o.seed = 6;
  const Scene c = GenerateScene(o);
  EXPECT_TRUE(c.mesh.vertices.size() != a.mesh.vertices.size() ||
              c.mesh.vertices[0] != a.mesh.vertices[0] ||
              c.regions[0].box.max() != a.regions[0].box.max());
}

TEST(Scene, BadOptionsThrow) {
  SceneOptions o;
  o.num_rooms = 0;
  EXPECT_THROW(GenerateScene(o), Error);
  o.num_rooms = 7;
  EXPECT_THROW(GenerateScene(o), Error);
  o.num_rooms = 2;
  o.type = "castle";
  try {
    GenerateScene(o);
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("castle"), std::string::npos);
  }
  o.type = "apartment";
  o.num_rooms = 1;
  o.look_alike = true;
  EXPECT_THROW(GenerateScene(o), Error);
}

TEST(Renderer, HitsEverywhereWithPositiveDepthAndExactFloorDepth) {
  SceneOptions so;
  so.num_rooms = 2;
  so.furniture_per_room = 0;
  so.paintings_per_room = 0;
  so.seed = 1;
  const Scene scene = GenerateScene(so);
  const Renderer renderer(scene);
  const PinholeCamera cam = PinholeCamera::FromFov(160, 90, M_PI / 2);
  const Eigen::Vector2d c = scene.regions[0].box.center();
  // Level view: everything is hit, depth positive and within the room.
  const RenderResult r =
      renderer.Render(cam, CameraPose(Eigen::Vector3d(c.x(), c.y(), 1.5), 0.3, 0.0, 0.0));
  int valid = 0;
  for (float d : r.depth.data) {
    EXPECT_GE(d, 0.0f);
    valid += d > 0;
  }
  EXPECT_EQ(valid, 160 * 90);
  // Straight down from 1.5 m onto an empty floor (rugs are 8 mm thick): the
  // centre pixel's z-depth is the height.
  const RenderResult down = renderer.Render(
      cam, CameraPose(Eigen::Vector3d(c.x() + 0.31, c.y() + 0.17, 1.5), 0.0, -M_PI / 2, 0.0));
  const float d0 = down.depth.at(80, 45);
  EXPECT_TRUE(std::abs(d0 - 1.5f) < 1e-4f || std::abs(d0 - 1.492f) < 1e-4f) << d0;
  // The image is not blank.
  std::set<int> values(r.rgb.data.begin(), r.rgb.data.end());
  EXPECT_GT(values.size(), 30u);
}

TEST(Renderer, DepthReprojectsIntoOtherViewsWithGroundTruthPoses) {
  SceneOptions so;
  so.num_rooms = 2;
  so.seed = 4;
  const Scene scene = GenerateScene(so);
  TrajectoryOptions to;
  to.num_agents = 1;
  to.num_frames = 40;
  to.seed = 4;
  const auto trajs = GenerateTrajectories(scene, to);
  const Renderer renderer(scene);
  const PinholeCamera cam = PinholeCamera::FromFov(160, 90, M_PI / 2);
  const Rigid3d& wa = trajs[0].world_from_cam[0];
  const Rigid3d& wb = trajs[0].world_from_cam[20];
  const RenderResult a = renderer.Render(cam, wa), b = renderer.Render(cam, wb);
  const Rigid3d b_from_a = wb.Inverse() * wa;
  // Where A's point lands inside a 2x2 pixel block of B that shows the same
  // triangle, B's depth there (inverse depth is affine in the pixel
  // coordinates on a plane, so interpolate 1/z) must equal the point's depth.
  int checked = 0;
  std::vector<double> errors;
  for (int v = 0; v < cam.height; ++v) {
    for (int u = 0; u < cam.width; ++u) {
      const float z = a.depth.at(u, v);
      if (!(z > 0)) continue;
      const Eigen::Vector3d pb = b_from_a * cam.Unproject(Eigen::Vector2d(u, v), z);
      if (pb.z() <= 0.05) continue;
      const Eigen::Vector2d uv = cam.Project(pb);
      const int u0 = static_cast<int>(std::floor(uv.x())), v0 = static_cast<int>(std::floor(uv.y()));
      if (u0 < 0 || v0 < 0 || u0 + 1 >= cam.width || v0 + 1 >= cam.height) continue;
      const int tri = a.triangle.at(u, v);
      bool same = true;
      for (int dv = 0; dv < 2; ++dv)
        for (int du = 0; du < 2; ++du) same = same && b.triangle.at(u0 + du, v0 + dv) == tri;
      if (!same) continue;
      const double fu = uv.x() - u0, fv = uv.y() - v0;
      const double inv = (1 - fu) * (1 - fv) / b.depth.at(u0, v0) + fu * (1 - fv) / b.depth.at(u0 + 1, v0) +
                         (1 - fu) * fv / b.depth.at(u0, v0 + 1) + fu * fv / b.depth.at(u0 + 1, v0 + 1);
      errors.push_back(std::abs(1.0 / inv - pb.z()));
      ++checked;
    }
  }
  ASSERT_GT(checked, 3000);
  std::sort(errors.begin(), errors.end());
  EXPECT_LT(errors[errors.size() / 2], 2e-4);
  EXPECT_LT(errors[errors.size() * 99 / 100], 2e-3);  // within a few mm
  EXPECT_LT(errors.back(), 5e-3);
}

TEST(Renderer, DepthNoiseGrowsWithDistanceAndDropsGrazingPixels) {
  DepthImage depth(2000, 2, 1, 0.0f);
  Image<float> inc(2000, 2, 1, 1.0f);
  for (int u = 0; u < 2000; ++u) {
    depth.at(u, 0) = 1.0f;
    depth.at(u, 1) = 4.0f;
  }
  inc.at(0, 0) = 0.05f;  // about 87 degrees: grazing
  DepthNoiseOptions no;
  no.dropout = 0;
  const DepthImage noisy = ApplyDepthNoise(depth, inc, no, 9);
  EXPECT_EQ(noisy.at(0, 0), 0.0f);
  double e1 = 0, e4 = 0;
  for (int u = 1; u < 2000; ++u) {
    e1 += std::pow(noisy.at(u, 0) - 1.0, 2);
    e4 += std::pow(noisy.at(u, 1) - 4.0, 2);
  }
  const double s1 = std::sqrt(e1 / 1999), s4 = std::sqrt(e4 / 1999);
  EXPECT_NEAR(s1, 0.0012 + 0.0019 * 0.36, 0.0005);
  EXPECT_NEAR(s4, 0.0012 + 0.0019 * 3.6 * 3.6, 0.003);
  const DepthImage again = ApplyDepthNoise(depth, inc, no, 9);
  EXPECT_EQ(again.data, noisy.data);
}

TEST(Trajectory, CollisionFreeSmoothAndAtWalkingSpeed) {
  SceneOptions so;
  so.num_rooms = 4;
  so.seed = 8;
  const Scene scene = GenerateScene(so);
  TrajectoryOptions to;
  to.num_agents = 3;
  to.num_frames = 450;
  to.seed = 8;
  to.overlap = 0.5;
  const auto trajs = GenerateTrajectories(scene, to);
  const FloorGrid grid = BuildFloorGrid(scene);
  ASSERT_EQ(trajs.size(), 3u);
  std::set<int> start_rooms;
  for (const AgentTrajectory& t : trajs) {
    ASSERT_EQ(t.world_from_cam.size(), 450u);
    start_rooms.insert(scene.RegionAt(t.world_from_cam[0].translation.head<2>()));
    double length = 0;
    for (std::size_t f = 0; f < t.world_from_cam.size(); ++f) {
      const Rigid3d& p = t.world_from_cam[f];
      // Distance to walls and furniture (grid clearance is measured between
      // cell centres: allow one cell).
      EXPECT_GE(grid.ClearanceAt(p.translation.head<2>()), to.clearance - grid.cell())
          << "frame " << f;
      EXPECT_NEAR(p.translation.z(), to.camera_height, 0.05);
      const Eigen::Matrix3d R = p.RotationMatrix();
      EXPECT_NEAR((R.transpose() * R - Eigen::Matrix3d::Identity()).norm(), 0.0, 1e-9);
      // Camera y axis (down) points mostly downwards in the z-up world.
      EXPECT_LT(R.col(1).z(), -0.7);
      if (f == 0) continue;
      const Rigid3d& q = t.world_from_cam[f - 1];
      const double step = (p.translation - q.translation).norm();
      length += step;
      EXPECT_LT(step * to.fps, 1.5) << "frame " << f;                       // m/s
      EXPECT_LT(p.rotation.angularDistance(q.rotation) * to.fps, 2.0) << f;  // rad/s
    }
    const double mean_speed = length / (449 / to.fps);
    EXPECT_GT(mean_speed, 0.6);
    EXPECT_LT(mean_speed, 1.2);
  }
  EXPECT_EQ(start_rooms.size(), 3u);  // each agent starts in a room of its own
}

TEST(Trajectory, MoreAgentsThanRoomsIsAnError) {
  SceneOptions so;
  so.num_rooms = 2;
  const Scene scene = GenerateScene(so);
  TrajectoryOptions to;
  to.num_agents = 4;  // two per room is fine
  EXPECT_NO_THROW(GenerateTrajectories(scene, to));
  to.num_agents = 5;
  try {
    GenerateTrajectories(scene, to);
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("agents"), std::string::npos) << e.what();
  }
  to.num_agents = 0;
  EXPECT_THROW(GenerateTrajectories(scene, to), Error);
}

TEST(Overlap, SetArithmetic) {
  const OverlapReport r = ComputeOverlap({{1, 2, 3, 4}, {3, 4, 5, 6, 7, 8, 9, 10}, {4, 100}});
  EXPECT_DOUBLE_EQ(r.pairwise[0][1], 0.5);
  EXPECT_DOUBLE_EQ(r.pairwise[1][0], 0.25);
  EXPECT_DOUBLE_EQ(r.pairwise[0][2], 0.25);
  EXPECT_DOUBLE_EQ(r.fraction[0], 0.5);
  EXPECT_DOUBLE_EQ(r.fraction[2], 0.5);
}

// Overlap figures of a walk, measured as SimulateDataset does (every 10th
// frame, 5 cm voxels) without writing files.
OverlapReport WalkOverlap(const SceneOptions& so, const TrajectoryOptions& to,
                          std::vector<AgentTrajectory>* trajs_out = nullptr,
                          Scene* scene_out = nullptr) {
  const Scene scene = GenerateScene(so);
  const auto trajs = GenerateTrajectories(scene, to);
  const Renderer renderer(scene);
  const PinholeCamera cam = PinholeCamera::FromFov(128, 72, M_PI / 2);
  std::vector<VoxelSet> sets;
  for (const auto& t : trajs) sets.push_back(ObservedVoxels(renderer, cam, t.world_from_cam, 10, 0.05));
  if (trajs_out) *trajs_out = trajs;
  if (scene_out) *scene_out = scene;
  return ComputeOverlap(sets);
}

TEST(Overlap, HighOnTheSharedRoute) {
  SceneOptions so;
  so.num_rooms = 2;
  so.seed = 3;
  TrajectoryOptions to;
  to.num_agents = 2;
  to.num_frames = 300;
  to.seed = 3;
  to.overlap = 1.0;
  const OverlapReport r = WalkOverlap(so, to);
  EXPECT_GT(r.fraction[0], 0.6);
  EXPECT_GT(r.fraction[1], 0.6);
}

TEST(Overlap, NearZeroForAgentsInRoomsApart) {
  // Three rooms in a row, one agent each, no shared route: the agents in the
  // two end rooms only share what both glimpse of the middle room through
  // the open doors.
  SceneOptions so;
  so.num_rooms = 3;
  so.seed = 3;
  TrajectoryOptions to;
  to.num_agents = 3;
  to.num_frames = 300;
  to.seed = 3;
  to.overlap = 0.0;
  to.return_to_start = false;
  std::vector<AgentTrajectory> trajs;
  Scene scene;
  const OverlapReport r = WalkOverlap(so, to, &trajs, &scene);
  std::vector<int> ends;
  for (int a = 0; a < 3; ++a) {
    ASSERT_EQ(trajs[a].home_rooms.size(), 1u);
    const std::string& name = scene.regions[trajs[a].home_rooms[0]].name;
    if (name == "room_0" || name == "room_2") ends.push_back(a);
  }
  ASSERT_EQ(ends.size(), 2u);
  EXPECT_LT(r.pairwise[ends[0]][ends[1]], 0.15);
  EXPECT_LT(r.pairwise[ends[1]][ends[0]], 0.15);
  for (int a = 0; a < 3; ++a) EXPECT_GT(r.voxels[a], 1000u);
}

TEST(Simulate, WritesReadableDatasetWithSameBytesEveryTime) {
  const SimulateOptions o = SmallOptions();
  const fs::path d1 = TempDir("det1"), d2 = TempDir("det2");
  SimulateDataset(o, d1.string());
  SimulateDataset(o, d2.string());
  const auto s1 = Snapshot(d1), s2 = Snapshot(d2);
  EXPECT_EQ(s1.size(), 2 * (2 * 24 + 1) + 6u);  // agents' frames + traj, 6 top-level files
  for (const auto& [name, bytes] : s1) {
    ASSERT_TRUE(s2.count(name)) << name;
    EXPECT_TRUE(bytes == s2.at(name)) << name << " differs between two runs";
  }
  // The io layer reads it back: frames, camera, ground-truth poses, depth.
  DatasetOptions dopt;
  dopt.format = "replica";
  const auto ds = OpenDataset(d1.string(), dopt);
  ASSERT_EQ(ds->agents.size(), 2u);
  const AgentSequence& a0 = *ds->agents[0];
  EXPECT_EQ(a0.NumFrames(), 24);
  EXPECT_EQ(a0.Camera().width, 160);
  EXPECT_NEAR(a0.Camera().fx, 80.0, 1e-9);  // 90 degrees
  ASSERT_TRUE(a0.HasGroundTruth());
  const Scene scene = GenerateScene(o.scene);
  const auto trajs = GenerateTrajectories(scene, o.trajectory);
  const Rigid3d gt = *a0.GroundTruthWorldFromCam(5);
  EXPECT_LT((gt.translation - trajs[0].world_from_cam[5].translation).norm(), 1e-9);
  // Stored depth equals the rendered depth to the PNG's resolution.
  const Renderer renderer(scene);
  const RenderResult r = renderer.Render(o.Camera(), trajs[0].world_from_cam[5], o.render);
  const DepthImage stored = a0.ReadDepth(5);
  for (std::size_t i = 0; i < r.depth.data.size(); ++i)
    ASSERT_NEAR(stored.data[i], r.depth.data[i], 0.5 / 6553.5 + 1e-6);
  fs::remove_all(d2);

  // Same parameters again: regenerated in place. Different ones: an error
  // naming the folder, and nothing is touched.
  EXPECT_NO_THROW(SimulateDataset(o, d1.string()));
  SimulateOptions other = o;
  other.scene.seed = 99;
  try {
    SimulateDataset(other, d1.string());
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find(d1.string()), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("seed"), std::string::npos) << e.what();
  }
  const auto s3 = Snapshot(d1);
  EXPECT_TRUE(s3 == s1);
  fs::remove_all(d1);
}

TEST(Simulate, RefusesFoldersThatAreNotItsDatasets) {
  const SimulateOptions o = SmallOptions();
  const fs::path d = TempDir("foreign");
  fs::create_directories(d);
  { std::ofstream(d / "notes.txt") << "mine"; }
  EXPECT_THROW(SimulateDataset(o, d.string()), Error);
  EXPECT_EQ(Snapshot(d).size(), 1u);
  fs::remove_all(d);
}

TEST(Simulate, BadOptionsAndPresets) {
  SimulateOptions o = SmallOptions();
  EXPECT_THROW(ApplyPreset("kinect-like", &o), Error);
  ApplyPreset("aria-like", &o);
  EXPECT_EQ(o.trajectory.num_agents, 3);
  EXPECT_EQ(o.Camera().width, 512);
  EXPECT_DOUBLE_EQ(o.Camera().fx, 280);
  ApplyPreset("replica-like", &o);
  EXPECT_EQ(o.trajectory.num_agents, 2);
  EXPECT_DOUBLE_EQ(o.Camera().cx, 599.5);
  const fs::path d = TempDir("bad");
  SimulateOptions zero = SmallOptions();
  zero.trajectory.num_agents = 0;
  EXPECT_THROW(SimulateDataset(zero, d.string()), Error);
  SimulateOptions crowd = SmallOptions();
  crowd.trajectory.num_agents = 5;  // 2 rooms hold at most 4 agents
  EXPECT_THROW(SimulateDataset(crowd, d.string()), Error);
  SimulateOptions ss = SmallOptions();
  ss.render.supersample = 3;
  EXPECT_THROW(SimulateDataset(ss, d.string()), Error);
  EXPECT_FALSE(fs::exists(d));  // nothing written
}

}  // namespace
}  // namespace magist3r::synthetic
