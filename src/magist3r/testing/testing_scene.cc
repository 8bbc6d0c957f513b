#include "magist3r/testing/testing_scene.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "magist3r/util/check.h"

namespace magist3r::testing {
namespace {

struct Box {
  Eigen::Vector3d lo, hi;
};

// World: y down (OpenCV-like), floor at y = +1.2, ceiling at y = -1.3.
const Box kRoom{{-2.5, -1.3, -2.0}, {2.5, 1.2, 2.0}};
const Box kObstacles[2] = {{{0.9, 0.4, 0.8}, {1.6, 1.2, 1.5}}, {{-1.8, -0.2, -1.2}, {-1.1, 1.2, -0.4}}};

std::uint32_t Hash(std::int64_t a, std::int64_t b, std::int64_t c) {
  std::uint64_t h = static_cast<std::uint64_t>(a) * 73856093u ^ static_cast<std::uint64_t>(b) * 19349663u ^
                    static_cast<std::uint64_t>(c) * 83492791u;
  h ^= h >> 13;
  h *= 0x5bd1e995u;
  h ^= h >> 15;
  return static_cast<std::uint32_t>(h);
}

class BoxRoomSequence : public AgentSequence {
 public:
  explicit BoxRoomSequence(const BoxRoomOptions& o)
      : o_(o), camera_(PinholeCamera::FromFov(o.width, o.height, o.hfov_deg * M_PI / 180.0)) {}

  std::string name() const override { return o_.name; }
  int NumFrames() const override { return o_.num_frames; }
  double Timestamp(int frame) const override { return frame / 30.0; }
  PinholeCamera Camera() const override { return camera_; }
  bool HasDepth() const override { return true; }
  bool HasGroundTruth() const override { return true; }
  std::string FrameSource(int frame) const override { return StrCat("box-room frame ", frame); }

  std::optional<Rigid3d> GroundTruthWorldFromCam(int frame) const override {
    const double s = o_.num_frames > 1 ? static_cast<double>(frame) / (o_.num_frames - 1) : 0.0;
    const double a = o_.start_angle + s * o_.arc;
    const Eigen::Vector3d centre(o_.radius * std::cos(a), 0.1 * std::sin(3 * a), o_.radius * std::sin(a));
    // Look outwards and a bit ahead, yaw about the (down) y axis, slight pitch.
    const double yaw = a + 0.9;
    const Eigen::Matrix3d R = (Eigen::AngleAxisd(-yaw, Eigen::Vector3d::UnitY()) *
                               Eigen::AngleAxisd(0.15 * std::sin(2 * a), Eigen::Vector3d::UnitX()))
                                  .toRotationMatrix();
    return Rigid3d(R, centre);
  }

  RgbImage ReadRgb(int frame) const override {
    Check(frame);
    RgbImage img(camera_.width, camera_.height, 3);
    Render(frame, &img, nullptr);
    return img;
  }
  DepthImage ReadDepth(int frame) const override {
    Check(frame);
    DepthImage d(camera_.width, camera_.height, 1);
    Render(frame, nullptr, &d);
    return d;
  }

 private:
  void Check(int frame) const {
    MAGIST3R_REQUIRE(frame >= 0 && frame < o_.num_frames, FrameSource(frame), ": no such frame");
    MAGIST3R_REQUIRE(std::find(o_.corrupt_frames.begin(), o_.corrupt_frames.end(), frame) ==
                         o_.corrupt_frames.end(),
                     FrameSource(frame), ": corrupt image");
  }

  void Render(int frame, RgbImage* rgb, DepthImage* depth) const {
    const Rigid3d T = *GroundTruthWorldFromCam(frame);
    const Eigen::Matrix3d R = T.RotationMatrix();
    for (int v = 0; v < camera_.height; ++v) {
      for (int u = 0; u < camera_.width; ++u) {
        const Eigen::Vector3d ray_cam = camera_.Ray(Eigen::Vector2d(u, v));  // z = 1
        const Eigen::Vector3d d = R * ray_cam;
        const BoxHit room = RayLeavesBox(kRoom.lo, kRoom.hi, T.translation, d);
        double t = room.t;
        int axis = room.axis;
        int material = axis;
        for (int b = 0; b < 2; ++b) {
          const auto hit = RayEntersBox(kObstacles[b].lo, kObstacles[b].hi, T.translation, d);
          if (hit && hit->t < t) {
            t = hit->t;
            axis = hit->axis;
            material = 3 + b;
          }
        }
        if (depth != nullptr) depth->at(u, v) = static_cast<float>(t);  // z-depth: ray z = 1
        if (rgb != nullptr) TestTexture(T.translation + t * d, axis, material, &rgb->at(u, v, 0));
      }
    }
  }

  BoxRoomOptions o_;
  PinholeCamera camera_;
};

}  // namespace

std::optional<BoxHit> RayEntersBox(const Eigen::Vector3d& lo, const Eigen::Vector3d& hi,
                                   const Eigen::Vector3d& o, const Eigen::Vector3d& d) {
  double t0 = 0, t1 = std::numeric_limits<double>::infinity();
  BoxHit hit;
  hit.axis = -1;
  for (int k = 0; k < 3; ++k) {
    if (std::abs(d[k]) < 1e-12) {
      if (o[k] < lo[k] || o[k] > hi[k]) return std::nullopt;
      continue;
    }
    double a = (lo[k] - o[k]) / d[k], c = (hi[k] - o[k]) / d[k];
    const bool entering_high = a > c;
    if (a > c) std::swap(a, c);
    if (a > t0) {
      t0 = a;
      hit.axis = k;
      hit.high = entering_high;
    }
    t1 = std::min(t1, c);
    if (t0 > t1) return std::nullopt;
  }
  if (hit.axis < 0 || t0 <= 1e-9) return std::nullopt;
  hit.t = t0;
  return hit;
}

BoxHit RayLeavesBox(const Eigen::Vector3d& lo, const Eigen::Vector3d& hi, const Eigen::Vector3d& o,
                    const Eigen::Vector3d& d) {
  BoxHit hit;
  hit.t = std::numeric_limits<double>::infinity();
  for (int k = 0; k < 3; ++k) {
    if (std::abs(d[k]) < 1e-12) continue;
    const double tk = ((d[k] > 0 ? hi[k] : lo[k]) - o[k]) / d[k];
    if (tk < hit.t) {
      hit.t = tk;
      hit.axis = k;
      hit.high = d[k] > 0;
    }
  }
  return hit;
}

void TestTexture(const Eigen::Vector3d& p, int axis, std::uint32_t material, std::uint8_t* rgb) {
  const int a1 = (axis + 1) % 3, a2 = (axis + 2) % 3;
  const auto c1 = static_cast<std::int64_t>(std::floor(p[a1] * 5.0));
  const auto c2 = static_cast<std::int64_t>(std::floor(p[a2] * 5.0));
  const std::uint32_t h = Hash(c1, c2, material);
  const double fine = 0.5 + 0.5 * std::sin(p[a1] * 31.0) * std::cos(p[a2] * 23.0);
  for (int c = 0; c < 3; ++c) {
    const double base = 40 + ((h >> (8 * c)) & 0xFF) * 0.6;
    rgb[c] = static_cast<std::uint8_t>(std::clamp(base + 40 * fine, 0.0, 255.0));
  }
}

std::unique_ptr<AgentSequence> MakeBoxRoomSequence(const BoxRoomOptions& options) {
  return std::make_unique<BoxRoomSequence>(options);
}

}  // namespace magist3r::testing
