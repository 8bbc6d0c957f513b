// Aria Synthetic Environments reader (see dataset_formats.h, "ase"): the
// fisheye frames are rectified into an upright pinhole camera.
#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>

#include <opencv2/imgproc.hpp>

#include "magist3r/geometry/fisheye624.h"
#include "magist3r/io/dataset_formats.h"
#include "magist3r/io/file_utils.h"
#include "magist3r/io/image_cv.h"
#include "magist3r/io/image_io.h"
#include "magist3r/util/check.h"
#include "magist3r/util/strings.h"

namespace fs = std::filesystem;

namespace magist3r {

Fisheye624 AseRgbFisheye(int image_size) {
  MAGIST3R_REQUIRE(image_size == 704 || image_size == 1408, "ASE RGB images are 704 or 1408 pixels square, got ",
                   image_size);
  // projectaria_tools' getAseRgbCalibration at 704 x 704.
  const Fisheye624 m = Fisheye624::FromParams(
      {297.6375381033778, 357.6599197217746, 349.1922497127481, 0.3650890375644368, -0.1738082418112771,
       -0.7534945484033189, 2.434788882752295, -2.57786220300886, 0.8788483538598834, 0.0008005198595407136,
       -0.000294237814554143, 0., 0., 0., 0.});
  return image_size == 704 ? m : m.Scaled(2.0);
}

double AseRgbValidRadius(int image_size) { return 1415.0 / 4.0 * image_size / 704.0; }

Rigid3d AseDeviceFromRgbCamera() {
  // projectaria_tools' getAseRgbCalibration: the camera's pose in the device
  // frame (get_transform_device_camera), quaternion w x y z.
  return Rigid3d(Eigen::Quaterniond(0.9441858687689326, 0.326409343828490850, 0.029274992008313648,
                                    0.033361059956531547)
                     .normalized(),
                 Eigen::Vector3d(-0.007530096566173914, -0.010908549841580260, -0.003598063315542823));
}

PinholeCamera AseRectifiedCamera(int size) {
  // projectaria_tools' get_linear_camera_calibration(size, size, f): the
  // fisheye's focal length (at 704 px) scaled to the rectified size.
  const double f = AseRgbFisheye(704).f * size / 512.0;
  return PinholeCamera(f, f, (size - 1) / 2.0, (size - 1) / 2.0, size, size);
}

Rigid3d AseFisheyeFromUpright() {
  // The upright image is the camera's image turned 90 degrees clockwise (as
  // the ASE tutorial shows it): upright pixel (u', v') = (H - 1 - v, u), so
  // an upright camera point (x', y', z) is the camera's (y', -x', z).
  Eigen::Matrix3d R;
  R << 0, 1, 0, -1, 0, 0, 0, 0, 1;
  return Rigid3d(R, Eigen::Vector3d::Zero());
}

namespace {

// DIR/folder/<prefix><index, 7 digits><ext>: ASE's file names.
std::string AseFile(const fs::path& dir, const char* folder, const char* prefix, long long index, const char* ext) {
  std::string n = std::to_string(index);
  n = std::string(n.size() < 7 ? 7 - n.size() : 0, '0') + n;
  return (dir / folder / (prefix + n + ext)).string();
}

// One scene = one agent. Frames are rectified on every read with maps
// computed once: for each pixel of the upright pinhole camera, where its ray
// lands in the fisheye image.
class AseSequence : public AgentSequence {
 public:
  AseSequence(std::string name, const fs::path& dir, std::vector<long long> indices,
              std::vector<double> timestamps, std::vector<std::optional<Rigid3d>> poses, bool has_depth,
              int fisheye_size, int size)
      : name_(std::move(name)),
        dir_(dir),
        indices_(std::move(indices)),
        timestamps_(std::move(timestamps)),
        poses_(std::move(poses)),
        has_depth_(has_depth),
        fisheye_size_(fisheye_size),
        camera_(AseRectifiedCamera(size)) {
    const Fisheye624 fish = AseRgbFisheye(fisheye_size);
    const double valid = AseRgbValidRadius(fisheye_size);
    map_x_ = cv::Mat(size, size, CV_32F);
    map_y_ = cv::Mat(size, size, CV_32F);
    ray_norm_.assign(static_cast<std::size_t>(size) * size, 0.0f);
    const Rigid3d fisheye_from_upright = AseFisheyeFromUpright();
    for (int v = 0; v < size; ++v)
      for (int u = 0; u < size; ++u) {
        const Eigen::Vector3d ray = fisheye_from_upright * camera_.Ray(Eigen::Vector2d(u, v));
        const Eigen::Vector2d px = fish.Project(ray);
        const bool ok = (px - Eigen::Vector2d(fish.cx, fish.cy)).norm() <= valid;
        map_x_.at<float>(v, u) = ok ? static_cast<float>(px.x()) : -1e4f;
        map_y_.at<float>(v, u) = ok ? static_cast<float>(px.y()) : -1e4f;
        ray_norm_[static_cast<std::size_t>(v) * size + u] = static_cast<float>(ray.norm());
      }
  }

  std::string name() const override { return name_; }
  int NumFrames() const override { return static_cast<int>(indices_.size()); }
  double Timestamp(int frame) const override { return timestamps_[Checked(frame)]; }
  PinholeCamera Camera() const override { return camera_; }
  bool HasDepth() const override { return has_depth_; }
  bool HasGroundTruth() const override {
    return std::any_of(poses_.begin(), poses_.end(), [](const auto& p) { return p.has_value(); });
  }
  std::optional<Rigid3d> GroundTruthWorldFromCam(int frame) const override { return poses_[Checked(frame)]; }

  RgbImage ReadRgb(int frame) const override {
    const std::string path = RgbPath(frame);
    const RgbImage fisheye = ReadRgbImage(path);
    CheckSize(fisheye.width, fisheye.height, path);
    cv::Mat out;
    cv::remap(ToCvMat(fisheye), out, map_x_, map_y_, cv::INTER_LINEAR, cv::BORDER_CONSTANT, cv::Scalar(0, 0, 0));
    RgbImage image(camera_.width, camera_.height, 3);
    std::memcpy(image.data.data(), out.data, image.data.size());
    return image;
  }

  DepthImage ReadDepth(int frame) const override {
    MAGIST3R_REQUIRE(has_depth_, "agent '", name_, "' has no depth (", RgbPath(frame), ")");
    const std::string path = DepthPath(frame);
    // Millimetres along the ray from the camera centre.
    const DepthImage distance = ReadDepthPng(path, 1000.0);
    CheckSize(distance.width, distance.height, path);
    DepthImage depth(camera_.width, camera_.height, 1, 0.0f);
    for (int v = 0; v < camera_.height; ++v)
      for (int u = 0; u < camera_.width; ++u) {
        const int x = static_cast<int>(std::lround(map_x_.at<float>(v, u)));
        const int y = static_cast<int>(std::lround(map_y_.at<float>(v, u)));
        if (x < 0 || y < 0 || x >= distance.width || y >= distance.height) continue;
        const float d = distance.at(x, y);
        if (d > 0) depth.at(u, v) = d / ray_norm_[static_cast<std::size_t>(v) * camera_.width + u];
      }
    return depth;
  }

  std::string FrameSource(int frame) const override { return RgbPath(frame); }

 private:
  std::size_t Checked(int frame) const {
    MAGIST3R_REQUIRE(frame >= 0 && frame < NumFrames(), "agent '", name_, "': frame ", frame,
                     " is out of range (", NumFrames(), " frames)");
    return static_cast<std::size_t>(frame);
  }
  std::string RgbPath(int frame) const { return AseFile(dir_, "rgb", "vignette", indices_[Checked(frame)], ".jpg"); }
  std::string DepthPath(int frame) const { return AseFile(dir_, "depth", "depth", indices_[Checked(frame)], ".png"); }
  void CheckSize(int w, int h, const std::string& path) const {
    MAGIST3R_REQUIRE(w == fisheye_size_ && h == fisheye_size_, path, ": image is ", w, "x", h,
                     ", the scene's first frame is ", fisheye_size_, "x", fisheye_size_);
  }

  std::string name_;
  fs::path dir_;
  std::vector<long long> indices_;
  std::vector<double> timestamps_;
  std::vector<std::optional<Rigid3d>> poses_;
  bool has_depth_;
  int fisheye_size_;
  PinholeCamera camera_;
  cv::Mat map_x_, map_y_;
  std::vector<float> ray_norm_;
};

struct AsePose {
  double timestamp = 0;
  Rigid3d world_from_device;
};

// trajectory.csv: a header, then per frame graph_uid, tracking_timestamp_us,
// utc_timestamp_ns, tx ty tz, qx qy qz qw of world_from_device, ...
std::vector<AsePose> ReadAseTrajectory(const std::string& path) {
  RequireFile(path, "ASE trajectory");
  std::vector<AsePose> out;
  const std::vector<TextLine> lines = ReadDataLines(path);
  MAGIST3R_REQUIRE(!lines.empty(), path, ": empty (expected a header line and one line per frame)");
  for (std::size_t i = 1; i < lines.size(); ++i) {
    const std::vector<std::string> f = Split(lines[i].text, ',');
    const std::string where = StrCat(path, ":", lines[i].number);
    MAGIST3R_REQUIRE(f.size() >= 10, where, ": expected at least 10 comma-separated fields (graph_uid, "
                     "tracking_timestamp_us, utc_timestamp_ns, tx ty tz, qx qy qz qw), got ", f.size());
    AsePose p;
    p.timestamp = ParseDouble(Trim(f[1]), where) * 1e-6;
    const Eigen::Vector3d t(ParseDouble(Trim(f[3]), where), ParseDouble(Trim(f[4]), where),
                            ParseDouble(Trim(f[5]), where));
    const Eigen::Quaterniond q(ParseDouble(Trim(f[9]), where), ParseDouble(Trim(f[6]), where),
                               ParseDouble(Trim(f[7]), where), ParseDouble(Trim(f[8]), where));
    MAGIST3R_REQUIRE(t.allFinite() && q.coeffs().allFinite() && std::abs(q.norm() - 1.0) < 1e-3, where,
                     ": the pose needs finite values and a unit quaternion (|q| = ", q.norm(), ")");
    p.world_from_device = Rigid3d(q.normalized(), t);
    out.push_back(p);
  }
  return out;
}

}  // namespace

std::unique_ptr<Dataset> OpenAseDataset(const std::string& scene, const DatasetOptions& options) {
  options.Check();
  RequireDirectory(scene, "ASE scene folder");
  fs::path dir = fs::path(scene);
  if (dir.filename().empty()) dir = dir.parent_path();
  RequireDirectory(dir / "rgb", "ASE rgb folder");
  std::vector<long long> all;
  for (const fs::path& f : ListFiles(dir / "rgb")) {
    const long long i = LowerExtension(f) == ".jpg" ? NumberedName(f, "vignette") : -1;
    if (i >= 0) all.push_back(i);
  }
  std::sort(all.begin(), all.end());
  MAGIST3R_REQUIRE(!all.empty(), (dir / "rgb").string(), ": no frames (vignette<7 digits>.jpg) in it");
  std::error_code ec;
  const bool has_depth = fs::is_directory(dir / "depth", ec);
  const std::string traj_path = (dir / "trajectory.csv").string();
  std::vector<AsePose> trajectory;
  if (fs::exists(traj_path, ec)) trajectory = ReadAseTrajectory(traj_path);

  int size = 0, h = 0;
  const std::string first = AseFile(dir, "rgb", "vignette", all[0], ".jpg");
  ReadImageSize(first, &size, &h);
  MAGIST3R_REQUIRE(size == h && (size == 704 || size == 1408), first, ": ASE RGB frames are 704x704 or 1408x1408, "
                   "got ", size, "x", h);
  std::vector<long long> indices;
  std::vector<double> timestamps;
  std::vector<std::optional<Rigid3d>> poses;
  const Rigid3d device_from_upright = AseDeviceFromRgbCamera() * AseFisheyeFromUpright();
  for (std::size_t k = 0; k < all.size(); k += options.stride) {
    const long long i = all[k];
    indices.push_back(i);
    if (has_depth) RequireFile(AseFile(dir, "depth", "depth", i, ".png"), StrCat("depth map of frame ", i));
    if (!trajectory.empty()) {
      MAGIST3R_REQUIRE(i < static_cast<long long>(trajectory.size()), traj_path, ": ", trajectory.size(),
                       " poses, but frame ", i, " exists (one line per frame, in frame order)");
      timestamps.push_back(trajectory[static_cast<std::size_t>(i)].timestamp);
      poses.push_back(trajectory[static_cast<std::size_t>(i)].world_from_device * device_from_upright);
    } else {
      timestamps.push_back(static_cast<double>(i) / options.fps);
      poses.push_back(std::nullopt);
    }
  }
  auto dataset = std::make_unique<Dataset>();
  dataset->root = scene;
  dataset->agents.push_back(std::make_unique<AseSequence>(dir.filename().string(), dir, std::move(indices),
                                                          std::move(timestamps), std::move(poses), has_depth,
                                                          size, options.ase_size));
  return dataset;
}

}  // namespace magist3r
