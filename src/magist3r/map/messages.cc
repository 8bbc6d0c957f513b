#include "magist3r/map/messages.h"

namespace magist3r {

SubmapMessage MakeSubmapMessage(const AgentMap& map, int index, const MessageOptions& options) {
  SubmapMessage m;
  m.agent = map.agent();
  // Only what the server uses travels: the keyframe's dense data, not every
  // frame's; with the features computed here, only the keyframe's depth.
  m.submap = map.submap(index);
  m.submap.DropDenseExceptKeyframe();
  if (options.descriptor) {
    auto features = std::make_shared<const KeyframeFeatures>(ExtractKeyframeFeatures(m.submap, options.orb));
    m.descriptor = options.descriptor->Compute(m.submap, *features);
    m.features = std::move(features);
  }
  if (!options.keyframe_dense && m.features) m.submap.KeepKeyframeDepthOnly();
  m.agent_from_submap = map.WorldFromSubmap(index);
  for (const SubmapEdge& e : map.edges()) {
    if (e.source == index) {
      m.has_edge_to_previous = true;
      m.edge_to_previous = e;
    }
  }
  return m;
}

std::size_t MessageBytes(const SubmapMessage& m) {
  std::size_t bytes = m.submap.MemoryBytes() + sizeof(SubmapMessage);
  bytes += m.descriptor.indices.size() * sizeof(std::uint32_t) + m.descriptor.values.size() * sizeof(float);
  if (m.features) {
    const KeyframeFeatures& f = *m.features;
    bytes += f.orb.keypoints.size() * (sizeof(Eigen::Vector2f) + sizeof(float) + sizeof(OrbDescriptor)) +
             f.points.size() * sizeof(Eigen::Vector3f) + f.coarse_depth.data.size() * sizeof(float);
  }
  return bytes;
}

}  // namespace magist3r
