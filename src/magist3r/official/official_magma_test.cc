// MAGMA at random weights through the official registration: its points are
// unrelated to the window's, so RansacSim3 must fail the gates and the
// fallbacks take over (the anchor frame where there is one, else frame by
// frame). Uses the torch-free MagmaRunner (the dev configuration's sizes).
#include <cmath>
#include <random>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include <fstream>

#include <nlohmann/json.hpp>

#include "magist3r/io/image_io.h"
#include "magist3r/nn/magma/magma_runner.h"
#include "magist3r/official/backbone_features.h"
#include "magist3r/official/registration.h"

namespace magist3r::official {
namespace {

// recon.py's load_frame, byte for byte: the centre square, Pillow's BICUBIC to
// 416 and LANCZOS to 224 (data/magma/load_frame/, made with Pillow by
// scripts/make_load_frame_vectors.py: up- and downsampling on both).
TEST(OfficialLoadFrame, MatchesPillowByteForByte) {
  const std::string dir = std::string(MAGIST3R_SOURCE_DIR) + "/data/magma/load_frame/";
  std::ifstream in(dir + "load_frame.json");
  const nlohmann::json doc = nlohmann::json::parse(in);
  const int hr_res = doc["hr_res"], l2w = doc["l2w_res"];
  ASSERT_EQ(doc["cases"].size(), 3u);
  for (const auto& c : doc["cases"]) {
    const RgbImage image = ReadRgbImage(dir + c["input"].get<std::string>());
    const RgbImage hr = ReadRgbImage(dir + c["hr"].get<std::string>());
    const RgbImage lr = ReadRgbImage(dir + c["lr"].get<std::string>());
    const LoadedFrame f = LoadFrame(image, hr_res, l2w);
    EXPECT_EQ(f.rgb, lr.data) << c["input"];
    int differ = 0;
    for (int y = 0; y < hr_res; ++y)
      for (int x = 0; x < hr_res; ++x)
        for (int ch = 0; ch < 3; ++ch) {
          const float v = f.chw[(static_cast<std::size_t>(ch) * hr_res + y) * hr_res + x] * 255.0f;
          differ += std::lround(v) != hr.at(x, y, ch);
        }
    EXPECT_EQ(differ, 0) << c["input"];
  }
}

const std::string kParity = std::string(MAGIST3R_SOURCE_DIR) + "/data/magma/parity/";

TEST(OfficialWithRandomMagma, FailsTheGatesAndFallsBack) {
  MagmaRunnerOptions o;
  o.random_weights = true;
  o.seed = 7;
  o.config = kParity + "dev.json";
  auto magma = MagmaRunner::Create(o);
  const MagmaConfig& c = magma->config();
  const int res = c.l2w_res, grid = c.num_tokens(), refs = 2, news = 3, v = refs + news;
  // A room's wall seen by every view: points at 2-3 m, camera frame = world frame.
  std::mt19937 rng(1);
  std::uniform_real_distribution<float> u(-1, 1);
  std::normal_distribution<float> g;
  auto points = [&](int views) {
    std::vector<float> p;
    for (int k = 0; k < views * res * res; ++k) {
      p.push_back(u(rng));
      p.push_back(u(rng));
      p.push_back(2.5f + 0.3f * u(rng));
    }
    return p;
  };
  auto tokens = [&](int n) {
    std::vector<float> t(n);
    for (float& x : t) x = g(rng);
    return t;
  };
  MagmaInput in;
  in.num_refs = refs;
  in.num_new = news;
  in.ref_pts = points(refs);
  in.src_pts = points(news);
  in.vggt_tokens = tokens(v * grid * c.vggt_dim);
  in.pose_tokens = tokens(v * c.num_pose_tokens * c.vggt_dim);
  in.salad_tokens = tokens(v * grid * c.salad_dim);
  const MagmaResult r = magma->Run(in);
  // The window's own points (src) against MAGMA's prediction of them.
  std::vector<Eigen::Vector3d> src, dst;
  std::vector<double> conf;
  const std::size_t per_view = static_cast<std::size_t>(res) * res;
  for (int j = 0; j < news; ++j) {
    for (std::size_t k = 0; k < per_view; ++k) {
      const std::size_t i = j * per_view + k, o3 = (refs * per_view + i) * 3;
      src.emplace_back(in.src_pts[3 * i], in.src_pts[3 * i + 1], in.src_pts[3 * i + 2]);
      dst.emplace_back(r.pts3d[o3], r.pts3d[o3 + 1], r.pts3d[o3 + 2]);
      conf.push_back(r.conf[refs * per_view + i]);
    }
  }
  const Sim3Estimate e = RansacSim3(src, dst, conf);
  double inlier_conf = 0;
  int count = 0;
  for (std::size_t i = 0; i < conf.size(); ++i) {
    if (!e.inliers[i]) continue;
    inlier_conf += conf[i];
    ++count;
  }
  inlier_conf = count ? inlier_conf / count : 0.0;
  const PlacementDecision none = DecidePlacement(e, inlier_conf, std::nullopt);
  std::printf("random MAGMA: inlier ratio %.3f, mean inlier confidence %.2f -> %s (%s)\n", e.inlier_ratio,
              inlier_conf, PlacementName(none.placement), none.reason.c_str());
  EXPECT_FALSE(none.gates.passed);
  EXPECT_EQ(none.placement, Placement::kPerFrame);
  const PlacementDecision with_anchor = DecidePlacement(e, inlier_conf, AnchorEstimate{Sim3d(), 0.01});
  EXPECT_EQ(with_anchor.placement, Placement::kAnchor);
}

}  // namespace
}  // namespace magist3r::official
