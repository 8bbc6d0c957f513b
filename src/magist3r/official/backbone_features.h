// The release's Backbones (nn/magma/magma_backbones.h) as the official
// pipeline's FeatureSource, and as the token provider over another source's
// point maps. Header only: the official library builds without LibTorch; only
// what links magist3r_nn (the command line, the trainer, the tests) includes it.
#pragma once

#include <algorithm>
#include <cstdint>
#include <utility>
#include <vector>

#include "magist3r/io/dataset.h"
#include "magist3r/nn/magma/magma_backbones.h"
#include "magist3r/nn/vggt/preprocess.h"
#include "magist3r/official/reconstructor.h"
#include "magist3r/util/check.h"

namespace magist3r::official {

// recon.py's load_frame: the centre square ((W - s) / 2, (H - s) / 2), then
// Pillow's BICUBIC to the backbones' resolution and Pillow's LANCZOS to
// MAGMA's size for the colours, both byte-exact (nn/vggt/preprocess.h; test
// OfficialLoadFrame against data/magma/load_frame/, made with Pillow).
struct LoadedFrame {
  std::vector<float> chw;          // [3, r, r] in [0, 1]
  std::vector<std::uint8_t> rgb;   // [res, res, 3]
};
inline LoadedFrame LoadFrame(const RgbImage& image, int r, int res) {
  const int side = std::min(image.width, image.height);
  MAGIST3R_REQUIRE(image.channels == 3 && side > 0, "load_frame: an RGB image is required");
  RgbImage square(side, side, 3);
  const int left = (image.width - side) / 2, top = (image.height - side) / 2;
  for (int y = 0; y < side; ++y) std::copy_n(image.row(y + top) + 3 * left, 3 * side, square.row(y));
  const RgbImage hr = side == r ? square : ResizeBicubicPil(square, r, r);
  const RgbImage lr = side == res ? square : ResizeLanczosPil(square, res, res);
  LoadedFrame f;
  f.chw.resize(static_cast<std::size_t>(3) * r * r);
  for (int y = 0; y < r; ++y)
    for (int x = 0; x < r; ++x)
      for (int c = 0; c < 3; ++c) f.chw[(static_cast<std::size_t>(c) * r + y) * r + x] = hr.at(x, y, c) / 255.0f;
  f.rgb = lr.data;
  return f;
}

// The release's Backbones as the official pipeline's FeatureSource.
class BackbonesFeatureSource : public FeatureSource {
 public:
  BackbonesFeatureSource(MagmaBackbones& b, const AgentSequence& seq, int resolution, int res)
      : backbones_(b), seq_(seq), resolution_(resolution), res_(res) {}
  std::vector<FrameFeatures> Predict(const std::vector<int>& frames) override {
    std::vector<float> images;
    std::vector<std::vector<std::uint8_t>> colours;
    for (int f : frames) {
      LoadedFrame l = LoadFrame(seq_.ReadRgb(f), resolution_, res_);
      images.insert(images.end(), l.chw.begin(), l.chw.end());
      colours.push_back(std::move(l.rgb));
    }
    const int v = static_cast<int>(frames.size());
    const BackboneFeatures b = backbones_.Run(images, v, resolution_, resolution_);
    const std::size_t px = static_cast<std::size_t>(b.res) * b.res, g2 = static_cast<std::size_t>(b.grid) * b.grid;
    std::vector<FrameFeatures> out(v);
    for (int k = 0; k < v; ++k) {
      FrameFeatures& f = out[k];
      f.frame = frames[k];
      f.world_points.resize(px);
      f.cam_points.resize(px);
      for (std::size_t i = 0; i < px; ++i) {
        const std::size_t o = (k * px + i) * 3;
        f.world_points[i] = Eigen::Vector3f(b.world_points[o], b.world_points[o + 1], b.world_points[o + 2]);
        f.cam_points[i] = Eigen::Vector3f(b.cam_points[o], b.cam_points[o + 1], b.cam_points[o + 2]);
      }
      f.depth_conf.assign(b.depth_conf.begin() + k * px, b.depth_conf.begin() + (k + 1) * px);
      for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 3; ++c) f.intrinsics(r, c) = b.intrinsics[k * 9 + r * 3 + c];
      for (int r = 0; r < 4; ++r)
        for (int c = 0; c < 4; ++c) f.window_from_cam(r, c) = b.c2w[k * 16 + r * 4 + c];
      auto slice = [k](const std::vector<float>& all, std::size_t per) {
        return std::vector<float>(all.begin() + k * per, all.begin() + (k + 1) * per);
      };
      f.vggt_tokens = slice(b.vggt_tokens, g2 * b.vggt_dim);
      f.pose_tokens = slice(b.pose_tokens, static_cast<std::size_t>(b.num_pose_tokens) * b.vggt_dim);
      f.salad_tokens = slice(b.salad_tokens, g2 * b.salad_dim);
      f.descriptor = slice(b.descriptor, static_cast<std::size_t>(b.descriptor_dim));
      if (!b.vggt_pre_tail.empty()) f.vggt_pre_tail = slice(b.vggt_pre_tail, b.vggt_pre_tail.size() / v);
      if (!b.salad_pre_tail.empty()) f.salad_pre_tail = slice(b.salad_pre_tail, b.salad_pre_tail.size() / v);
      f.patch_h = b.patch_h;
      f.patch_w = b.patch_w;
      f.salad_grid_h = b.salad_grid_h;
      f.salad_grid_w = b.salad_grid_w;
      f.rgb = std::move(colours[k]);
    }
    seconds += b.seconds;
    return out;
  }
  double seconds = 0;

 private:
  MagmaBackbones& backbones_;
  const AgentSequence& seq_;
  int resolution_, res_;
};

// MAGMA's tokens and the SALAD descriptor of `from` moved into `to`, frame by frame.
inline void TakeTokens(std::vector<FrameFeatures> from, std::vector<FrameFeatures>* to) {
  MAGIST3R_REQUIRE(from.size() == to->size(), "token source: ", from.size(), " frames for ", to->size());
  for (std::size_t k = 0; k < from.size(); ++k) {
    (*to)[k].vggt_tokens = std::move(from[k].vggt_tokens);
    (*to)[k].pose_tokens = std::move(from[k].pose_tokens);
    (*to)[k].salad_tokens = std::move(from[k].salad_tokens);
    (*to)[k].descriptor = std::move(from[k].descriptor);
    (*to)[k].vggt_pre_tail = std::move(from[k].vggt_pre_tail);
    (*to)[k].salad_pre_tail = std::move(from[k].salad_pre_tail);
    (*to)[k].patch_h = from[k].patch_h;
    (*to)[k].patch_w = from[k].patch_w;
    (*to)[k].salad_grid_h = from[k].salad_grid_h;
    (*to)[k].salad_grid_w = from[k].salad_grid_w;
  }
}

// Point maps, confidences and cameras of `points` (e.g. the simulated
// source through PointMapFeatureSource), MAGMA's tokens and the SALAD
// descriptor of the backbones on the same frames: how the magma-tiny model is
// trained and run on generated scenes.
class BackboneTokensSource : public FeatureSource {
 public:
  BackboneTokensSource(FeatureSource& points, BackbonesFeatureSource& tokens) : points_(points), tokens_(tokens) {}
  std::vector<FrameFeatures> Predict(const std::vector<int>& frames) override {
    std::vector<FrameFeatures> out = points_.Predict(frames);
    TakeTokens(tokens_.Predict(frames), &out);
    return out;
  }

 private:
  FeatureSource& points_;
  BackbonesFeatureSource& tokens_;
};

}  // namespace magist3r::official
