#include "magist3r/testing/testing_rooms.h"

#include "magist3r/testing/testing_scene.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "magist3r/util/check.h"

namespace magist3r::testing {
namespace {

class RoomSequence : public AgentSequence {
 public:
  RoomSequence(RoomScene scene, RoomSequenceOptions o)
      : scene_(std::move(scene)),
        o_(std::move(o)),
        camera_(PinholeCamera::FromFov(o_.width, o_.height, o_.hfov_deg * M_PI / 180.0)) {}

  std::string name() const override { return o_.name; }
  int NumFrames() const override { return static_cast<int>(o_.world_from_cam.size()); }
  double Timestamp(int frame) const override { return frame / 30.0; }
  PinholeCamera Camera() const override { return camera_; }
  bool HasDepth() const override { return true; }
  bool HasGroundTruth() const override { return true; }
  std::string FrameSource(int frame) const override { return StrCat("room frame ", frame); }
  std::optional<Rigid3d> GroundTruthWorldFromCam(int frame) const override { return o_.world_from_cam.at(frame); }
  RgbImage ReadRgb(int frame) const override {
    RgbImage img(camera_.width, camera_.height, 3);
    Render(frame, &img, nullptr);
    return img;
  }
  DepthImage ReadDepth(int frame) const override {
    DepthImage d(camera_.width, camera_.height, 1);
    Render(frame, nullptr, &d);
    return d;
  }

 private:
  void Render(int frame, RgbImage* rgb, DepthImage* depth) const {
    MAGIST3R_REQUIRE(frame >= 0 && frame < NumFrames(), FrameSource(frame), ": no such frame");
    const Rigid3d T = o_.world_from_cam[frame];
    const Eigen::Matrix3d R = T.RotationMatrix();
    for (int v = 0; v < camera_.height; ++v)
      for (int u = 0; u < camera_.width; ++u) {
        const Eigen::Vector3d d = R * camera_.Ray(Eigen::Vector2d(u, v));
        BoxHit hit = RayLeavesBox(scene_.bounds.lo, scene_.bounds.hi, T.translation, d);
        const TexturedBox* box = &scene_.bounds;
        for (const TexturedBox& b : scene_.obstacles) {
          const auto entry = RayEntersBox(b.lo, b.hi, T.translation, d);
          if (entry && entry->t < hit.t) {
            hit = *entry;
            box = &b;
          }
        }
        if (depth != nullptr) depth->at(u, v) = static_cast<float>(hit.t);
        if (rgb != nullptr) {
          // Texture in the box's own frame (its low corner), per face.
          TestTexture(T.translation + hit.t * d - box->lo, hit.axis,
                      static_cast<std::uint32_t>(box->texture * 16 + hit.axis * 2 + (hit.high ? 1 : 0)),
                      &rgb->at(u, v, 0));
        }
      }
  }

  RoomScene scene_;
  RoomSequenceOptions o_;
  PinholeCamera camera_;
};

double KeyframeScale(const Submap& s, const AgentSequence& seq) {
  const DenseFrame* d = s.Dense(s.Keyframe().frame);
  MAGIST3R_CHECK(d != nullptr, "submap without a dense keyframe");
  const DepthImage gt = seq.ReadDepth(s.Keyframe().frame);
  std::vector<double> r;
  for (int v = 0; v < d->depth.height; ++v)
    for (int u = 0; u < d->depth.width; ++u) {
      const int x = std::min(gt.width - 1, static_cast<int>((u + 0.5) * gt.width / d->depth.width));
      const int y = std::min(gt.height - 1, static_cast<int>((v + 0.5) * gt.height / d->depth.height));
      if (d->depth.at(u, v) > 0 && gt.at(x, y) > 0) r.push_back(d->depth.at(u, v) / gt.at(x, y));
    }
  MAGIST3R_CHECK(!r.empty(), "keyframe without valid depth");
  std::nth_element(r.begin(), r.begin() + r.size() / 2, r.end());
  return r[r.size() / 2];
}

}  // namespace

std::unique_ptr<AgentSequence> MakeRoomSequence(const RoomScene& scene, const RoomSequenceOptions& options) {
  return std::make_unique<RoomSequence>(scene, options);
}

std::vector<Rigid3d> CircleTrajectory(const Eigen::Vector3d& centre, double radius, double start_angle, double arc,
                                      int num_frames, double yaw_offset) {
  std::vector<Rigid3d> poses;
  for (int f = 0; f < num_frames; ++f) {
    const double s = num_frames > 1 ? static_cast<double>(f) / (num_frames - 1) : 0.0;
    const double a = start_angle + s * arc;
    const Eigen::Vector3d c = centre + Eigen::Vector3d(radius * std::cos(a), 0.1 * std::sin(3 * a), radius * std::sin(a));
    const double yaw = a + yaw_offset;
    const Eigen::Matrix3d R = (Eigen::AngleAxisd(-yaw, Eigen::Vector3d::UnitY()) *
                               Eigen::AngleAxisd(0.15 * std::sin(2 * a), Eigen::Vector3d::UnitX()))
                                  .toRotationMatrix();
    poses.emplace_back(R, c);
  }
  return poses;
}

std::vector<Submap> BuildSimulatedSubmaps(const AgentSequence& seq, const WindowOptions& wo,
                                          const SimulatedSourceOptions& so, int first_id, int max_submaps,
                                          bool keep_window_ends) {
  const auto windows = PlanWindows(seq.NumFrames(), wo);
  SimulatedSource source(so);
  std::vector<Submap> out;
  for (const Window& w : windows) {
    if (max_submaps >= 0 && static_cast<int>(out.size()) >= max_submaps) break;
    WindowInput in;
    in.sequence = &seq;
    in.frames = w.frames;
    in.window_index = w.index;
    for (int f : in.frames) {
      in.rgb.push_back(seq.ReadRgb(f));
      in.depth.push_back(seq.ReadDepth(f));
    }
    // The ends are what a pipeline keeps densely (the frames shared with the
    // neighbouring windows) when the submap enters its agent's map.
    std::vector<int> keep;
    if (keep_window_ends) keep = {w.frames.front(), w.frames.back()};
    out.push_back(BuildSubmap(source.Predict(in), w, seq, keep, SubmapOptions(), first_id + w.index));
  }
  return out;
}

Sim3d TrueWorldFromSubmap(const Submap& submap, const AgentSequence& seq) {
  const double s = KeyframeScale(submap, seq);
  const Rigid3d w0 = *seq.GroundTruthWorldFromCam(submap.frames.front().frame);
  // p_world = R (p_submap / s) + t
  return Sim3d(1.0 / s, w0.rotation, w0.translation);
}

LoopGroundTruthKeyframe GroundTruthKeyframe(const Submap& submap, const AgentSequence& seq) {
  LoopGroundTruthKeyframe k;
  k.agent = submap.agent;
  k.submap_id = submap.id;
  k.camera = seq.Camera();
  k.world_from_cam = *seq.GroundTruthWorldFromCam(submap.Keyframe().frame);
  k.depth = seq.ReadDepth(submap.Keyframe().frame);
  return k;
}

}  // namespace magist3r::testing
