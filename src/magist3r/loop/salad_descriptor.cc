#include "magist3r/loop/salad_descriptor.h"

#include <algorithm>

#include "magist3r/util/check.h"

namespace magist3r {

SaladDescriptor::SaladDescriptor(const SaladRunnerOptions& options) : runner_(SaladRunner::Create(options)) {
  dimension_ = runner_->aggregator_sizes().descriptor_dim();
}

DescriptorVector SaladDescriptor::ComputeFromImage(const RgbImage& image) const {
  MAGIST3R_REQUIRE(!image.empty() && image.channels == 3, "SALAD descriptor: the image must be RGB, got ",
                   image.width, "x", image.height, "x", image.channels);
  const int w = image.width, h = image.height;
  std::vector<float> chw(static_cast<std::size_t>(3) * w * h);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      for (int c = 0; c < 3; ++c)
        chw[(static_cast<std::size_t>(c) * h + y) * w + x] = image.at(x, y, c) / 255.0f;
  SaladResult r;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    r = runner_->Run(chw, 1, h, w);
  }
  DescriptorVector v;
  v.dimension = r.descriptor_dim;
  v.values = std::move(r.descriptor);
  return v;
}

DescriptorVector SaladDescriptor::Compute(const Submap& submap, const KeyframeFeatures&) const {
  const DenseFrame* dense = submap.Dense(submap.Keyframe().frame);
  MAGIST3R_REQUIRE(dense != nullptr && !dense->rgb.empty(), "submap ", submap.id, " of agent '", submap.agent,
                   "': the SALAD descriptor needs the keyframe's RGB image (frame ", submap.Keyframe().frame, ")");
  return ComputeFromImage(dense->rgb);
}

double SaladDescriptor::Score(const DescriptorVector& a, const DescriptorVector& b) const {
  MAGIST3R_CHECK(a.indices.empty() && b.indices.empty() && a.values.size() == b.values.size(),
                 "SALAD descriptors must be dense and of one size");
  double dot = 0;
  for (std::size_t i = 0; i < a.values.size(); ++i) dot += static_cast<double>(a.values[i]) * b.values[i];
  return std::clamp(dot, 0.0, 1.0);
}

}  // namespace magist3r
