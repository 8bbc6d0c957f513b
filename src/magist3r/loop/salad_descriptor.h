// The SALAD global descriptor (nn/salad, the MAGiSt3R release's place
// recognition) behind GlobalDescriptor: the keyframe's RGB image through
// DINOv2 + SALAD (resized to the network's resolution inside), a dense
// L2-normalised vector, scored by max(0, cosine). Built only with LibTorch.
#pragma once

#include <memory>
#include <mutex>
#include <string>

#include "magist3r/loop/global_descriptor.h"
#include "magist3r/nn/salad/salad_runner.h"

namespace magist3r {

class SaladDescriptor : public GlobalDescriptor {
 public:
  // Throws magist3r::Error naming the weights or option that is wrong.
  explicit SaladDescriptor(const SaladRunnerOptions& options);
  std::string name() const override { return "salad"; }
  int dimension() const override { return dimension_; }
  DescriptorVector Compute(const Submap& submap, const KeyframeFeatures& features) const override;
  DescriptorVector ComputeFromImage(const RgbImage& image) const override;
  double Score(const DescriptorVector& a, const DescriptorVector& b) const override;

 private:
  std::unique_ptr<SaladRunner> runner_;
  int dimension_ = 0;
  mutable std::mutex mutex_;  // one image at a time through the network (agents' threads share it)
};

}  // namespace magist3r
