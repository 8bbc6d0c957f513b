#include "magist3r/frontend/rgbd_source.h"

#include <cmath>
#include <cstring>
#include <limits>
#include <optional>

#include <open3d/camera/PinholeCameraIntrinsic.h>
#include <open3d/geometry/Image.h>
#include <open3d/geometry/RGBDImage.h>
#include <open3d/pipelines/odometry/Odometry.h>

#include "magist3r/frontend/resample.h"
#include "magist3r/util/check.h"

namespace magist3r {
namespace {

namespace odo = open3d::pipelines::odometry;

std::shared_ptr<open3d::geometry::RGBDImage> ToOpen3d(const RgbImage& rgb, const DepthImage& depth,
                                                      double max_depth) {
  open3d::geometry::Image color, d;
  color.Prepare(rgb.width, rgb.height, 3, 1);
  std::memcpy(color.data_.data(), rgb.data.data(), rgb.data.size());
  d.Prepare(depth.width, depth.height, 1, 4);
  std::memcpy(d.data_.data(), depth.data.data(), depth.data.size() * sizeof(float));
  return open3d::geometry::RGBDImage::CreateFromColorAndDepth(color, d, /*depth_scale=*/1.0,
                                                              max_depth,
                                                              /*convert_rgb_to_intensity=*/true);
}

// Fraction of valid pixels of `depth` (camera `cam`) that land, moved by
// prev_from_cur, on a pixel of `prev_depth` whose depth agrees within tol.
double Fitness(const PinholeCamera& cam, const DepthImage& depth, const DepthImage& prev_depth,
               const Rigid3d& prev_from_cur, double tol, double max_depth) {
  int valid = 0, good = 0;
  for (int v = 0; v < depth.height; v += 2) {
    for (int u = 0; u < depth.width; u += 2) {
      const float d = depth.at(u, v);
      if (!(d > 0) || d > max_depth) continue;
      ++valid;
      const Eigen::Vector3d p = prev_from_cur * cam.Unproject(Eigen::Vector2d(u, v), d);
      if (p.z() <= 0) continue;
      const Eigen::Vector2d uv = cam.Project(p);
      const int x = static_cast<int>(std::lround(uv.x())), y = static_cast<int>(std::lround(uv.y()));
      if (x < 0 || y < 0 || x >= depth.width || y >= depth.height) continue;
      const float dp = prev_depth.at(x, y);
      if (dp > 0 && std::abs(dp - p.z()) < tol) ++good;
    }
  }
  return valid > 0 ? static_cast<double>(good) / valid : 0.0;
}

}  // namespace

void RgbdSourceOptions::Check() const {
  MAGIST3R_REQUIRE(max_width >= 0, "rgbd source: option max_width must be >= 0, got ", max_width);
  MAGIST3R_REQUIRE(max_depth > 0, "rgbd source: option max_depth must be > 0, got ", max_depth);
  MAGIST3R_REQUIRE(fitness_tolerance > 0, "rgbd source: option fitness_tolerance must be > 0");
  MAGIST3R_REQUIRE(depth_falloff > 0, "rgbd source: option depth_falloff must be > 0");
  MAGIST3R_REQUIRE(!iterations.empty(), "rgbd source: option iterations must not be empty");
  for (int it : iterations)
    MAGIST3R_REQUIRE(it >= 1, "rgbd source: every odometry iteration count must be >= 1");
}

RgbdSource::RgbdSource(const RgbdSourceOptions& options) : options_(options) { options_.Check(); }

WindowPrediction RgbdSource::Predict(const WindowInput& input) {
  MAGIST3R_CHECK(input.sequence != nullptr);
  const AgentSequence& seq = *input.sequence;
  MAGIST3R_REQUIRE(input.depth.size() == input.frames.size(),
                   "source 'rgbd' needs depth for every frame of agent '", seq.name(), "'");
  const PinholeCamera native = seq.Camera();
  int w = native.width, h = native.height;
  if (options_.max_width > 0 && w > options_.max_width) {
    w = options_.max_width;
    h = std::max(1, static_cast<int>(std::lround(static_cast<double>(native.height) * w / native.width)));
  }
  const PinholeCamera cam = native.Scaled(w, h);
  const open3d::camera::PinholeCameraIntrinsic intrinsic(w, h, cam.fx, cam.fy, cam.cx, cam.cy);
  const odo::OdometryOption odo_options(options_.iterations, 0.07, 0.0, options_.max_depth);

  auto prepare_depth = [&](const DepthImage& depth) {
    DepthImage d = ResizeDepthNearest(depth, w, h);
    for (float& v : d.data)
      if (!(v > 0) || !std::isfinite(v) || v > options_.max_depth) v = 0.f;
    return d;
  };
  // One odometry step: prev_from_cur, or nothing if it failed.
  Rigid3d velocity;  // the last step, as the next initial guess
  auto track = [&](const open3d::geometry::RGBDImage& cur, const open3d::geometry::RGBDImage& prev)
      -> std::optional<Rigid3d> {
    const auto [ok, prev_from_cur_m, info] = odo::ComputeRGBDOdometry(
        cur, prev, intrinsic, velocity.ToMatrix4(), odo::RGBDOdometryJacobianFromHybridTerm(),
        odo_options);
    (void)info;
    if (!ok) return std::nullopt;
    velocity = Rigid3d::FromMatrix4(prev_from_cur_m);
    return velocity;
  };

  WindowPrediction out;
  out.metric_scale = true;
  const std::size_t n = input.frames.size();
  out.frames.resize(n);
  std::shared_ptr<open3d::geometry::RGBDImage> prev_rgbd;
  const float nan = std::numeric_limits<float>::quiet_NaN();
  for (std::size_t i = 0; i < n; ++i) {
    FramePrediction& fp = out.frames[i];
    fp.frame = input.frames[i];
    fp.camera = cam;
    fp.rgb = ResizeRgbArea(input.rgb[i], w, h);
    fp.depth = prepare_depth(input.depth[i]);
    auto rgbd = ToOpen3d(fp.rgb, fp.depth, options_.max_depth);
    double fitness = 1.0;
    if (i == 0) {
      fp.window_from_cam = Rigid3d::Identity();
    } else {
      const FramePrediction& prev = out.frames[i - 1];
      // Track through the video frames between the two window frames (a
      // tracker runs at the camera's rate), then onto this frame.
      std::optional<Rigid3d> prev_from_cur = Rigid3d::Identity();
      auto last = prev_rgbd;
      if (options_.track_intermediate_frames) {
        for (int f = prev.frame + 1; f < fp.frame && prev_from_cur; ++f) {
          std::shared_ptr<open3d::geometry::RGBDImage> mid;
          try {
            mid = ToOpen3d(ResizeRgbArea(seq.ReadRgb(f), w, h), prepare_depth(seq.ReadDepth(f)),
                           options_.max_depth);
          } catch (const Error&) {
            continue;  // an unreadable intermediate frame: track over it
          }
          const auto step = track(*mid, *last);
          if (!step) continue;
          prev_from_cur = *prev_from_cur * *step;
          last = mid;
        }
      }
      const auto step = track(*rgbd, *last);
      if (step && prev_from_cur) {
        const Rigid3d total = *prev_from_cur * *step;
        fitness = Fitness(cam, fp.depth, prev.depth, total, options_.fitness_tolerance,
                          options_.max_depth);
        fp.window_from_cam = prev.window_from_cam * total;
      } else {
        ++failed_steps_;
        fitness = 0.0;
        fp.window_from_cam = prev.window_from_cam;
      }
    }
    fp.confidence = ConfidenceImage(w, h, 1, 0.f);
    fp.point_map.assign(static_cast<std::size_t>(w) * h, Eigen::Vector3f::Constant(nan));
    for (int v = 0; v < h; ++v) {
      for (int u = 0; u < w; ++u) {
        const float d = fp.depth.at(u, v);
        if (!(d > 0)) continue;
        const double falloff = 1.0 / (1.0 + (d / options_.depth_falloff) * (d / options_.depth_falloff));
        fp.confidence.at(u, v) = fitness > 0 ? static_cast<float>(1.0 + 9.0 * fitness * falloff) : 0.f;
        fp.point_map[static_cast<std::size_t>(v) * w + u] =
            (fp.window_from_cam * cam.Unproject(Eigen::Vector2d(u, v), d)).cast<float>();
      }
    }
    prev_rgbd = rgbd;
  }
  return out;
}

}  // namespace magist3r
