#include "magist3r/frontend/vggt_source.h"

#include <filesystem>
#include <limits>

#include "magist3r/util/check.h"

namespace magist3r {

VggtSource::VggtSource(const VggtRunnerOptions& options) : keep_tokens_(options.keep_tokens) {
  if (!options.random_weights) {
    MAGIST3R_REQUIRE(!options.weights.empty(),
                     "source 'vggt' needs the network's weights (option --weights FILE).\n",
                     VggtWeightsHelp());
    MAGIST3R_REQUIRE(std::filesystem::is_regular_file(options.weights), "--weights: '",
                     options.weights, "' does not exist.\n", VggtWeightsHelp());
  }
  runner_ = VggtRunner::Create(options);
}

WindowPrediction VggtSource::Predict(const WindowInput& input) {
  VggtPrediction p;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    try {
      p = runner_->Predict(input.rgb);
    } catch (const Error& e) {
      // Name the window's frames: the cause may be the images.
      const bool named = !input.frames.empty() &&
                         (input.frame_sequences.size() == input.frames.size() ||
                          (input.frame_sequences.empty() && input.sequence != nullptr));
      const std::size_t last = input.frames.size() - 1;
      const std::string where =
          named ? StrCat(" (", input.SequenceOf(0).FrameSource(input.frames.front()), " .. ",
                         input.SequenceOf(last).FrameSource(input.frames.back()), ")")
                : std::string();
      ThrowError("window ", input.window_index, where, ": ", e.what());
    }
  }
  MAGIST3R_CHECK(p.frames.size() == input.frames.size());
  WindowPrediction out;
  out.metric_scale = false;
  out.frames.resize(p.frames.size());
  const float nan = std::numeric_limits<float>::quiet_NaN();
  for (std::size_t i = 0; i < p.frames.size(); ++i) {
    VggtFrame& v = p.frames[i];
    FramePrediction& f = out.frames[i];
    f.frame = input.frames[i];
    f.camera = v.camera;
    f.window_from_cam = v.cam_from_world.Inverse();
    f.depth = std::move(v.depth);
    f.confidence = std::move(v.depth_confidence);
    f.rgb = std::move(v.image);
    const int w = f.depth.width, h = f.depth.height;
    f.point_map.assign(static_cast<std::size_t>(w) * h, Eigen::Vector3f::Constant(nan));
    for (int y = 0; y < h; ++y) {
      for (int x = 0; x < w; ++x) {
        const float d = f.depth.at(x, y);
        if (!(d > 0)) continue;
        f.point_map[static_cast<std::size_t>(y) * w + x] =
            (f.window_from_cam * f.camera.Unproject(Eigen::Vector2d(x, y), d)).cast<float>();
      }
    }
  }
  if (keep_tokens_) {
    // Tokens come as [S, ...]: one slice per frame.
    for (const VggtTensor& t : p.tokens) {
      if (t.shape.empty() || t.shape[0] != static_cast<std::int64_t>(out.frames.size())) continue;
      const std::size_t per = t.data.size() / out.frames.size();
      for (std::size_t i = 0; i < out.frames.size(); ++i) {
        FeatureTensor ft;
        ft.name = t.name;
        ft.shape.assign(t.shape.begin() + 1, t.shape.end());
        ft.data.assign(t.data.begin() + i * per, t.data.begin() + (i + 1) * per);
        out.frames[i].features.push_back(std::move(ft));
      }
    }
  }
  return out;
}

}  // namespace magist3r
