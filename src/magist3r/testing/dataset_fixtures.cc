#include "magist3r/testing/dataset_fixtures.h"

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>

#include <nlohmann/json.hpp>

#include "magist3r/io/dataset_formats.h"
#include "magist3r/io/image_io.h"
#include "magist3r/util/check.h"

namespace fs = std::filesystem;

namespace magist3r::testing {

namespace {

std::string Padded(long long i, int digits) {
  std::string s = std::to_string(i);
  return std::string(s.size() < static_cast<std::size_t>(digits) ? digits - s.size() : 0, '0') + s;
}

nlohmann::json Rows(const Eigen::MatrixXd& m) {
  nlohmann::json rows = nlohmann::json::array();
  for (int r = 0; r < m.rows(); ++r) {
    nlohmann::json row = nlohmann::json::array();
    for (int c = 0; c < m.cols(); ++c) row.push_back(m(r, c));
    rows.push_back(row);
  }
  return rows;
}

// Bilinear colour of `image` at (x, y); black outside.
std::array<double, 3> Bilinear(const RgbImage& image, double x, double y) {
  std::array<double, 3> out{0, 0, 0};
  const int x0 = static_cast<int>(std::floor(x)), y0 = static_cast<int>(std::floor(y));
  const double ax = x - x0, ay = y - y0;
  for (int dy = 0; dy < 2; ++dy)
    for (int dx = 0; dx < 2; ++dx) {
      const int xx = std::clamp(x0 + dx, 0, image.width - 1), yy = std::clamp(y0 + dy, 0, image.height - 1);
      const double w = (dx ? ax : 1 - ax) * (dy ? ay : 1 - ay);
      for (int c = 0; c < 3; ++c) out[c] += w * image.at(xx, yy, c);
    }
  return out;
}

}  // namespace

void WriteScanNetPPScene(const AgentSequence& seq, const std::string& scene, int depth_width, int stride) {
  MAGIST3R_CHECK(seq.HasDepth() && seq.HasGroundTruth() && stride >= 1);
  const fs::path dir = fs::path(scene) / "iphone";
  fs::create_directories(dir / "rgb");
  fs::create_directories(dir / "depth");
  const PinholeCamera c = seq.Camera();
  const double s = static_cast<double>(depth_width) / c.width;
  const int depth_height = static_cast<int>(std::lround(c.height * s));
  const PinholeCamera d(c.fx * s, c.fy * s, c.cx * s, c.cy * s, depth_width, depth_height);
  nlohmann::json meta = nlohmann::json::object();
  for (int f = 0, n = 0; f < seq.NumFrames(); f += stride, ++n) {
    const std::string stem = "frame_" + Padded(n, 6);
    WriteRgbImage((dir / "rgb" / (stem + ".jpg")).string(), seq.ReadRgb(f), 98);
    const DepthImage full = seq.ReadDepth(f);
    DepthImage small(depth_width, depth_height, 1, 0.0f);
    for (int v = 0; v < depth_height; ++v)
      for (int u = 0; u < depth_width; ++u) {
        const Eigen::Vector2d px = c.Project(d.Ray(Eigen::Vector2d(u, v)));
        const int x = static_cast<int>(std::lround(px.x())), y = static_cast<int>(std::lround(px.y()));
        if (x >= 0 && y >= 0 && x < c.width && y < c.height) small.at(u, v) = full.at(x, y);
      }
    WriteDepthPng((dir / "depth" / (stem + ".png")).string(), small, 1000.0);
    const Rigid3d T = *seq.GroundTruthWorldFromCam(f);
    Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
    m.topLeftCorner<3, 3>() = T.rotation.toRotationMatrix();
    m.topRightCorner<3, 1>() = T.translation;
    meta[stem] = {{"intrinsic", Rows(c.K())}, {"aligned_pose", Rows(m)}, {"pose", Rows(m)},
                  {"timestamp", seq.Timestamp(f)}};
  }
  std::ofstream(dir / "pose_intrinsic_imu.json") << meta.dump(1) << "\n";
}

void WriteAseScene(const AgentSequence& seq, const std::string& scene, int stride) {
  MAGIST3R_CHECK(seq.HasDepth() && seq.HasGroundTruth() && stride >= 1);
  const fs::path dir(scene);
  fs::create_directories(dir / "rgb");
  fs::create_directories(dir / "depth");
  const int size = 704;
  const Fisheye624 fish = AseRgbFisheye(size);
  const double valid = AseRgbValidRadius(size);
  const PinholeCamera c = seq.Camera();
  const Rigid3d upright_from_fisheye = AseFisheyeFromUpright().Inverse();
  const Rigid3d upright_from_device = (AseDeviceFromRgbCamera() * AseFisheyeFromUpright()).Inverse();
  std::ofstream traj(dir / "trajectory.csv");
  traj << "graph_uid,tracking_timestamp_us,utc_timestamp_ns,tx_world_device,ty_world_device,tz_world_device,"
          "qx_world_device,qy_world_device,qz_world_device,qw_world_device\n";
  for (int f = 0, n = 0; f < seq.NumFrames(); f += stride, ++n) {
    const RgbImage rgb = seq.ReadRgb(f);
    const DepthImage depth = seq.ReadDepth(f);
    RgbImage out(size, size, 3);
    DepthImage distance(size, size, 1, 0.0f);
    for (int v = 0; v < size; ++v)
      for (int u = 0; u < size; ++u) {
        if ((Eigen::Vector2d(u, v) - Eigen::Vector2d(fish.cx, fish.cy)).norm() > valid) continue;
        const Eigen::Vector3d ray = fish.Unproject(Eigen::Vector2d(u, v));
        const Eigen::Vector3d up = upright_from_fisheye * ray;
        if (!(up.z() > 0)) continue;
        const Eigen::Vector2d px = c.Project(up);
        if (!c.InImage(px)) continue;
        const auto colour = Bilinear(rgb, px.x(), px.y());
        for (int k = 0; k < 3; ++k) out.at(u, v, k) = static_cast<std::uint8_t>(std::lround(colour[k]));
        const float z = depth.at(static_cast<int>(std::lround(px.x())), static_cast<int>(std::lround(px.y())));
        if (z > 0) distance.at(u, v) = static_cast<float>(z * ray.norm() / ray.z());
      }
    WriteRgbImage((dir / "rgb" / ("vignette" + Padded(n, 7) + ".jpg")).string(), out, 98);
    WriteDepthPng((dir / "depth" / ("depth" + Padded(n, 7) + ".png")).string(), distance, 1000.0);
    const Rigid3d world_from_device = *seq.GroundTruthWorldFromCam(f) * upright_from_device;
    const Eigen::Quaterniond q = world_from_device.rotation;
    char line[512];
    std::snprintf(line, sizeof line, "0,%lld,0,%.9f,%.9f,%.9f,%.12f,%.12f,%.12f,%.12f\n",
                  static_cast<long long>(std::llround(seq.Timestamp(f) * 1e6)), world_from_device.translation.x(),
                  world_from_device.translation.y(), world_from_device.translation.z(), q.x(), q.y(), q.z(), q.w());
    traj << line;
  }
}

}  // namespace magist3r::testing
