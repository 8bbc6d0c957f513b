#include "magist3r/loop/loop_detector.h"

#include "magist3r/util/check.h"

namespace magist3r {

void LoopDetectorOptions::Check() const {
  descriptor.Check();
  orb.Check();
  database.Check();
  verification.Check();
}

LoopDetector::LoopDetector(const LoopDetectorOptions& options)
    : LoopDetector(options, std::shared_ptr<const GlobalDescriptor>(CreateGlobalDescriptor(options.descriptor))) {}

LoopDetector::LoopDetector(const LoopDetectorOptions& options, std::shared_ptr<const GlobalDescriptor> descriptor)
    : options_(options), descriptor_(std::move(descriptor)), database_(descriptor_, options.database) {
  options_.Check();
}

std::vector<DetectedLoop> LoopDetector::Process(const Submap& submap) {
  auto features = std::make_shared<const KeyframeFeatures>(ExtractKeyframeFeatures(submap, options_.orb));
  DescriptorVector d = descriptor_->Compute(submap, *features);
  return Process(submap.agent, submap.id, std::move(d), std::move(features));
}

std::vector<DetectedLoop> LoopDetector::Process(const std::string& agent, int submap_id,
                                                DescriptorVector descriptor,
                                                std::shared_ptr<const KeyframeFeatures> features) {
  MAGIST3R_CHECK(features != nullptr, "LoopDetector::Process needs keyframe features");
  std::vector<DetectedLoop> out;
  const KeyframeQuery q = database_.Query(agent, descriptor);
  for (const LoopCandidate& c : q.candidates) {
    DetectedLoop loop;
    loop.query_agent = agent;
    loop.query_submap = submap_id;
    loop.candidate_agent = c.agent;
    loop.candidate_submap = c.submap_id;
    loop.raw_score = c.raw_score;
    loop.score = c.score;
    loop.verification = VerifyLoop(*features, *database_.entry(c.entry).features, options_.verification);
    out.push_back(std::move(loop));
  }
  database_.Add(KeyframeEntry{agent, submap_id, std::move(descriptor), std::move(features)});
  return out;
}

}  // namespace magist3r
