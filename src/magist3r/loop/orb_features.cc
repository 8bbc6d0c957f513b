#include "magist3r/loop/orb_features.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>

#include <opencv2/features2d.hpp>
#include <opencv2/imgproc.hpp>

#include "magist3r/io/image_cv.h"
#include "magist3r/util/check.h"

namespace magist3r {

void OrbOptions::Check() const {
  MAGIST3R_REQUIRE(max_features >= 1 && max_features <= 100000, "--orb-features must be in [1, 100000], got ", max_features);
  MAGIST3R_REQUIRE(scale_factor > 1.0 && scale_factor <= 4.0,
                   "OrbOptions.scale_factor must be in (1, 4], got ", scale_factor);
  MAGIST3R_REQUIRE(num_levels >= 1 && num_levels <= 16,
                   "OrbOptions.num_levels must be in [1, 16], got ", num_levels);
  MAGIST3R_REQUIRE(fast_threshold >= 1 && fast_threshold <= 255,
                   "OrbOptions.fast_threshold must be in [1, 255], got ", fast_threshold);
  MAGIST3R_REQUIRE(edge_threshold >= 3 && edge_threshold <= 64,
                   "OrbOptions.edge_threshold must be in [3, 64], got ", edge_threshold);
  MAGIST3R_REQUIRE(coarse_depth_width >= 4, "OrbOptions.coarse_depth_width must be >= 4, got ",
                   coarse_depth_width);
  MAGIST3R_REQUIRE(views >= 1 && views <= 8, "--loop-views must be in [1, 8], got ", views);
}

OrbFeatures ExtractOrb(const RgbImage& image, const OrbOptions& options) {
  options.Check();
  OrbFeatures out;
  if (image.empty()) return out;
  MAGIST3R_CHECK(image.channels == 3 || image.channels == 1, "ExtractOrb: 1 or 3 channels");
  cv::Mat grey;
  const cv::Mat mat = ToCvMat(image);
  if (image.channels == 3)
    cv::cvtColor(mat, grey, cv::COLOR_RGB2GRAY);
  else
    grey = mat;
  // patchSize must not exceed the border, or ORB drops keypoints near it.
  auto orb = cv::ORB::create(options.max_features, static_cast<float>(options.scale_factor),
                             options.num_levels, options.edge_threshold, 0, 2,
                             cv::ORB::HARRIS_SCORE, options.edge_threshold,
                             options.fast_threshold);
  std::vector<cv::KeyPoint> keypoints;
  cv::Mat descriptors;
  orb->detectAndCompute(grey, cv::noArray(), keypoints, descriptors);
  if (keypoints.empty()) return out;
  MAGIST3R_CHECK(descriptors.type() == CV_8U && descriptors.cols == 32 &&
                     descriptors.rows == static_cast<int>(keypoints.size()),
                 "unexpected ORB descriptor layout");
  out.keypoints.reserve(keypoints.size());
  out.sizes.reserve(keypoints.size());
  out.descriptors.resize(keypoints.size());
  for (std::size_t i = 0; i < keypoints.size(); ++i) {
    out.keypoints.emplace_back(keypoints[i].pt.x, keypoints[i].pt.y);
    out.sizes.push_back(keypoints[i].size);
    std::memcpy(out.descriptors[i].data(), descriptors.ptr<std::uint8_t>(static_cast<int>(i)), 32);
  }
  return out;
}

int KeyframeFeatures::NumValidPoints() const {
  int n = 0;
  for (const auto& p : points) n += std::isfinite(p.x());
  return n;
}

namespace {

// One view's features: ORB on its RGB, lifted through its point map.
KeyframeFeatures ExtractViewFeatures(const Submap& submap, const DenseFrame* dense, const OrbOptions& options) {
  KeyframeFeatures f;
  f.camera = dense->camera;
  f.submap_from_cam = dense->submap_from_cam;
  f.metric_scale = submap.metric_scale;
  f.orb = ExtractOrb(dense->rgb, options);

  const int w = dense->depth.width, h = dense->depth.height;
  const bool has_conf = !dense->confidence.empty();
  auto usable = [&](int u, int v) {
    const float d = dense->depth.at(u, v);
    if (!(d > 0) || !std::isfinite(d)) return false;
    return !has_conf || dense->confidence.at(u, v) >= submap.confidence_threshold;
  };
  // RGB and depth share the source's resolution; guard anyway.
  const double sx = w > 0 ? static_cast<double>(w) / std::max(1, dense->rgb.width) : 0;
  const double sy = h > 0 ? static_cast<double>(h) / std::max(1, dense->rgb.height) : 0;
  const float nan = std::numeric_limits<float>::quiet_NaN();
  f.points.assign(f.orb.keypoints.size(), Eigen::Vector3f(nan, nan, nan));
  const bool has_points = dense->point_map.size() == static_cast<std::size_t>(w) * h;
  for (std::size_t i = 0; i < f.orb.keypoints.size(); ++i) {
    const int u = static_cast<int>(std::lround((f.orb.keypoints[i].x() + 0.5) * sx - 0.5));
    const int v = static_cast<int>(std::lround((f.orb.keypoints[i].y() + 0.5) * sy - 0.5));
    if (u < 0 || v < 0 || u >= w || v >= h || !usable(u, v)) continue;
    if (has_points) {
      const Eigen::Vector3f& p = dense->point_map[static_cast<std::size_t>(v) * w + u];
      if (p.allFinite()) f.points[i] = p;
    } else {
      const Eigen::Vector3d pc = dense->camera.Unproject(Eigen::Vector2d(u, v), dense->depth.at(u, v));
      f.points[i] = (dense->submap_from_cam * pc).cast<float>();
    }
  }

  // Coarse depth and the median depth.
  std::vector<float> valid;
  valid.reserve(static_cast<std::size_t>(w) * h / 4 + 1);
  const int stride = std::max(1, w / options.coarse_depth_width);
  const int cw = std::max(1, w / stride), ch = std::max(1, h / stride);
  f.coarse_depth = DepthImage(cw, ch, 1, 0.0f);
  for (int y = 0; y < ch; ++y)
    for (int x = 0; x < cw; ++x) {
      const int u = std::min(w - 1, x * stride + stride / 2), v = std::min(h - 1, y * stride + stride / 2);
      if (usable(u, v)) f.coarse_depth.at(x, y) = dense->depth.at(u, v);
    }
  for (int v = 0; v < h; v += 2)
    for (int u = 0; u < w; u += 2)
      if (usable(u, v)) valid.push_back(dense->depth.at(u, v));
  if (!valid.empty()) {
    std::nth_element(valid.begin(), valid.begin() + valid.size() / 2, valid.end());
    f.median_depth = valid[valid.size() / 2];
  }
  // Coarse pixel x samples fine pixel x * stride + floor(stride / 2), so its
  // camera is the fine one with the principal point shifted and all divided.
  PinholeCamera c = dense->camera;
  const double off = std::floor(stride / 2.0);
  c.fx /= stride;
  c.fy /= stride;
  c.cx = (c.cx - off) / stride;
  c.cy = (c.cy - off) / stride;
  c.width = cw;
  c.height = ch;
  f.coarse_camera = c;
  return f;
}

}  // namespace

KeyframeFeatures ExtractKeyframeFeatures(const Submap& submap, const OrbOptions& options) {
  options.Check();
  MAGIST3R_REQUIRE(!submap.frames.empty(), "submap ", submap.id, " of agent '", submap.agent,
                   "' has no frames");
  const int key = submap.Keyframe().frame;
  const DenseFrame* dense = submap.Dense(key);
  MAGIST3R_REQUIRE(dense != nullptr, "submap ", submap.id, " of agent '", submap.agent,
                   "' keeps no dense data for its keyframe (frame ", key, "): loop detection needs it");
  MAGIST3R_REQUIRE(!dense->rgb.empty(), "submap ", submap.id, " of agent '", submap.agent,
                   "': the keyframe has no RGB image");
  KeyframeFeatures f = ExtractViewFeatures(submap, dense, options);
  if (options.views > 1) {
    // The other dense frames with RGB, farthest from the keyframe first (the
    // most different viewpoints), ties to the earlier frame.
    std::vector<const DenseFrame*> others;
    for (const DenseFrame& d : submap.dense)
      if (d.frame != key && !d.rgb.empty() && !d.depth.empty()) others.push_back(&d);
    std::stable_sort(others.begin(), others.end(), [key](const DenseFrame* a, const DenseFrame* b) {
      const int da = std::abs(a->frame - key), db = std::abs(b->frame - key);
      return da != db ? da > db : a->frame < b->frame;
    });
    if (static_cast<int>(others.size()) > options.views - 1) others.resize(options.views - 1);
    for (const DenseFrame* d : others) {
      KeyframeFeatures v = ExtractViewFeatures(submap, d, options);
      if (v.median_depth > 0) f.other_views.push_back(std::move(v));
    }
  }
  return f;
}

}  // namespace magist3r
