#include "magist3r/frontend/vggt_omega_source.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <limits>

#include <Eigen/Geometry>

#include "magist3r/nn/vggt_omega/vggt_omega_preprocess.h"
#include "magist3r/util/check.h"

namespace magist3r {
namespace {

const VggtTensor& Find(const std::vector<VggtTensor>& out, const std::string& name) {
  for (const auto& t : out)
    if (t.name == name) return t;
  ThrowError("VGGT-Omega gave no '", name, "' output (does its --vggt-omega-config have the camera and dense heads?)");
}

}  // namespace

void VggtOmegaSourceOptions::Check() const {
  ParseVggtOmegaPreprocessMode(mode);
  MAGIST3R_REQUIRE(resolution >= 16 && resolution <= 4096, "source 'vggt-omega': resolution must be in [16, 4096], "
                   "got ", resolution);
  MAGIST3R_REQUIRE(!runner.weights.empty() || runner.random_weights,
                   "source 'vggt-omega' needs the network's weights (option --weights or --vggt-omega-weights FILE).\n",
                   VggtOmegaWeightsHelp());
  MAGIST3R_REQUIRE(runner.random_weights || std::filesystem::is_regular_file(runner.weights), "VGGT-Omega weights '",
                   runner.weights, "' do not exist.\n", VggtOmegaWeightsHelp());
  runner.Check();
}

VggtOmegaSource::VggtOmegaSource(const VggtOmegaSourceOptions& options) : options_(options) {
  options_.Check();
  runner_ = VggtOmegaRunner::Create(options_.runner);
}

WindowPrediction VggtOmegaSource::Predict(const WindowInput& input) {
  const int patch = runner_->config().patch_size;
  const VggtInputBatch batch =
      PreprocessBatchForVggtOmega(input.rgb, ParseVggtOmegaPreprocessMode(options_.mode), options_.resolution, patch);
  std::vector<VggtTensor> raw;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    try {
      raw = runner_->RunRaw(batch.data, batch.frames, batch.height, batch.width);
    } catch (const Error& e) {
      ThrowError("window ", input.window_index, ": ", e.what());
    }
  }
  const int s = batch.frames, h = batch.height, w = batch.width;
  const VggtTensor& depth = Find(raw, "depth");
  const VggtTensor& conf = Find(raw, "depth_conf");
  const VggtTensor& extrinsic = Find(raw, "extrinsic");
  const VggtTensor& intrinsic = Find(raw, "intrinsic");
  WindowPrediction out;
  out.frames.resize(s);
  const float nan = std::numeric_limits<float>::quiet_NaN();
  const std::size_t px = static_cast<std::size_t>(h) * w;
  for (int i = 0; i < s; ++i) {
    FramePrediction& f = out.frames[i];
    f.frame = input.frames[i];
    const float* K = &intrinsic.data[i * 9];
    f.camera = PinholeCamera(K[0], K[4], K[2], K[5], w, h);
    const float* E = &extrinsic.data[i * 12];
    Eigen::Matrix3d r;
    r << E[0], E[1], E[2], E[4], E[5], E[6], E[8], E[9], E[10];
    Rigid3d cam_from_window;
    cam_from_window.rotation = Eigen::Quaterniond(r).normalized();
    cam_from_window.translation = Eigen::Vector3d(E[3], E[7], E[11]);
    f.window_from_cam = cam_from_window.Inverse();
    f.depth = DepthImage(w, h);
    f.confidence = ConfidenceImage(w, h);
    f.rgb = RgbImage(w, h, 3);
    f.point_map.assign(px, Eigen::Vector3f::Constant(nan));
    for (std::size_t p = 0; p < px; ++p) {
      const float d = depth.data[i * px + p];
      f.depth.data[p] = std::isfinite(d) && d > 0 ? d : 0.0f;
      f.confidence.data[p] = std::isfinite(conf.data[i * px + p]) ? conf.data[i * px + p] : 0.0f;
      for (int c = 0; c < 3; ++c)
        f.rgb.data[3 * p + c] = static_cast<std::uint8_t>(
            std::clamp(std::lround(batch.data[(static_cast<std::size_t>(i) * 3 + c) * px + p] * 255.0), 0L, 255L));
      if (!(f.depth.data[p] > 0)) continue;
      const int x = static_cast<int>(p % w), y = static_cast<int>(p / w);
      f.point_map[p] = (f.window_from_cam * f.camera.Unproject(Eigen::Vector2d(x, y), f.depth.data[p])).cast<float>();
    }
    out.non_finite_pixels += SanitizePrediction(f);
  }
  if (options_.keep_tokens) {
    for (const auto& [name, as] : {std::pair<const char*, const char*>{"patch_tokens", "vggt_patch_tokens"},
                                   {"camera_and_register_tokens", "pose_tokens"}}) {
      const VggtTensor& t = Find(raw, name);
      const std::size_t per = t.data.size() / s;
      for (int i = 0; i < s; ++i) {
        FeatureTensor ft;
        ft.name = as;
        ft.shape.assign(t.shape.begin() + 1, t.shape.end());
        ft.data.assign(t.data.begin() + i * per, t.data.begin() + (i + 1) * per);
        out.frames[i].features.push_back(std::move(ft));
      }
    }
  }
  return out;
}

}  // namespace magist3r
