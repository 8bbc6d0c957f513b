#include "magist3r/official/point_map_features.h"

#include <algorithm>
#include <cmath>
#include <random>

#include "magist3r/util/check.h"

namespace magist3r::official {
namespace {

const FeatureTensor* FindFeature(const FramePrediction& p, const std::string& name) {
  for (const auto& f : p.features)
    if (f.name == name) return &f;
  return nullptr;
}

}  // namespace

PointMapFeatureSource::PointMapFeatureSource(PointMapSource& source, const AgentSequence& sequence, int res,
                                             const TokenSizes& sizes, bool synthetic_tokens)
    : source_(source), sequence_(sequence), res_(res), sizes_(sizes), synthetic_tokens_(synthetic_tokens) {
  MAGIST3R_REQUIRE(res >= 1, "official feature source: res must be >= 1, got ", res);
}

std::vector<FrameFeatures> PointMapFeatureSource::Predict(const std::vector<int>& frames) {
  std::vector<std::pair<const AgentSequence*, int>> list;
  for (int f : frames) list.emplace_back(&sequence_, f);
  return FeaturesOf(source_.Predict(ReadJointWindow(list, source_.NeedsDepth(), calls_++)), frames);
}

std::vector<FrameFeatures> PointMapFeatureSource::FeaturesOf(const WindowPrediction& pred,
                                                             const std::vector<int>& frames) const {
  MAGIST3R_REQUIRE(pred.frames.size() == frames.size(), "source ", source_.name(), " predicted ", pred.frames.size(),
                   " frames for ", frames.size());
  std::vector<FrameFeatures> out;
  const std::size_t pixels = static_cast<std::size_t>(res_) * res_;
  for (std::size_t k = 0; k < frames.size(); ++k) {
    const FramePrediction& p = pred.frames[k];
    FrameFeatures f;
    f.frame = frames[k];
    f.window_from_cam = p.window_from_cam.ToMatrix4();
    const Eigen::Matrix4d cam_from_window = f.window_from_cam.inverse();
    const int w = p.depth.width, h = p.depth.height, side = std::min(w, h);
    const int x0 = (w - side) / 2, y0 = (h - side) / 2;
    // The camera of the centre square at res x res (pixel x there samples x * side / res).
    const double scale = static_cast<double>(res_) / side;
    f.intrinsics << p.camera.fx * scale, 0, (p.camera.cx - x0) * scale, 0, p.camera.fy * scale,
        (p.camera.cy - y0) * scale, 0, 0, 1;
    f.world_points.resize(pixels);
    f.cam_points.resize(pixels);
    f.depth_conf.resize(pixels);
    f.rgb.resize(3 * pixels);
    for (int y = 0; y < res_; ++y) {
      for (int x = 0; x < res_; ++x) {
        // Nearest pixel of the centre square (F.interpolate nearest: floor(dst * scale)).
        const int sx = x0 + std::min(side - 1, static_cast<int>(std::floor(x * static_cast<double>(side) / res_)));
        const int sy = y0 + std::min(side - 1, static_cast<int>(std::floor(y * static_cast<double>(side) / res_)));
        const std::size_t i = static_cast<std::size_t>(y) * res_ + x, si = static_cast<std::size_t>(sy) * w + sx;
        const Eigen::Vector3f pw = p.point_map[si];
        f.world_points[i] = pw;
        f.cam_points[i] = pw.allFinite()
                              ? Eigen::Vector3f((cam_from_window.topLeftCorner<3, 3>() * pw.cast<double>() +
                                                 cam_from_window.topRightCorner<3, 1>())
                                                    .cast<float>())
                              : pw;
        f.depth_conf[i] = p.confidence.data[si];
        if (!p.rgb.empty() && p.rgb.width == w && p.rgb.height == h)
          for (int c = 0; c < 3; ++c) f.rgb[3 * i + c] = p.rgb.at(sx, sy, c);
      }
    }
    const std::size_t grid2 = static_cast<std::size_t>(sizes_.grid) * sizes_.grid;
    const std::pair<const char*, std::size_t> wanted[] = {
        {"vggt_tokens", grid2 * sizes_.vggt_dim},
        {"pose_tokens", static_cast<std::size_t>(sizes_.num_pose_tokens) * sizes_.vggt_dim},
        {"salad_tokens", grid2 * sizes_.salad_dim},
        {"salad_descriptor", static_cast<std::size_t>(sizes_.descriptor_dim)}};
    std::vector<float>* targets[] = {&f.vggt_tokens, &f.pose_tokens, &f.salad_tokens, &f.descriptor};
    std::mt19937 rng(static_cast<std::uint32_t>(frames[k]) * 2654435761u + 1);
    std::normal_distribution<float> normal;
    for (int t = 0; t < 4; ++t) {
      const FeatureTensor* ft = FindFeature(p, wanted[t].first);
      if (ft) {
        MAGIST3R_REQUIRE(ft->data.size() == wanted[t].second, "source ", source_.name(), ": feature '",
                         wanted[t].first, "' of frame ", frames[k], " has ", ft->data.size(), " values, MAGMA needs ",
                         wanted[t].second);
        *targets[t] = ft->data;
        continue;
      }
      if (leave_tokens_empty_) continue;
      MAGIST3R_REQUIRE(synthetic_tokens_, "source ", source_.name(), " gives no '", wanted[t].first,
                       "' for MAGMA and SALAD (use a source that runs VGGT-Omega and SALAD, or --synthetic-tokens to "
                       "exercise the pipeline's logic with random ones)");
      targets[t]->resize(wanted[t].second);
      for (float& v : *targets[t]) v = normal(rng);
    }
    double norm = 0;
    for (float v : f.descriptor) norm += static_cast<double>(v) * v;
    if (norm > 0)
      for (float& v : f.descriptor) v = static_cast<float>(v / std::sqrt(norm));
    out.push_back(std::move(f));
  }
  return out;
}

}  // namespace magist3r::official
