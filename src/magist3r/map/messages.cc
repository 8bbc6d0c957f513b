#include "magist3r/map/messages.h"

#include <algorithm>
#include <cmath>

#include "magist3r/frontend/resample.h"

namespace magist3r {

SubmapMessage MakeSubmapMessage(const AgentMap& map, int index, const MessageOptions& options) {
  SubmapMessage m;
  m.agent = map.agent();
  // Only what the server uses travels: the keyframe's dense data, not every
  // frame's; with the features computed here, only the keyframe's depth.
  m.submap = map.submap(index);
  if (options.descriptor) {
    // Before the other frames' dense data goes: the features of its other
    // views (OrbOptions::views) come from them.
    auto features = std::make_shared<const KeyframeFeatures>(ExtractKeyframeFeatures(m.submap, options.orb));
    m.descriptor = options.descriptor->Compute(m.submap, *features);
    m.features = std::move(features);
  }
  m.submap.DropDenseExceptKeyframe();
  if (!options.keyframe_dense && m.features) {
    m.submap.KeepKeyframeDepthOnly();
    const int w = options.keyframe_depth_width;
    for (DenseFrame& d : m.submap.dense) {
      if (w <= 0 || d.depth.empty() || d.depth.width <= w) continue;
      const int h = std::max(1, static_cast<int>(std::lround(static_cast<double>(d.depth.height) * w / d.depth.width)));
      d.depth = ResizeDepthNearest(d.depth, w, h);
      d.camera = d.camera.Scaled(w, h);
    }
  }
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
    for (int i = 0; i < m.features->NumViews(); ++i) {
      const KeyframeFeatures& f = m.features->View(i);
      bytes += f.orb.keypoints.size() * (sizeof(Eigen::Vector2f) + sizeof(float) + sizeof(OrbDescriptor)) +
               f.points.size() * sizeof(Eigen::Vector3f) + f.coarse_depth.data.size() * sizeof(float);
    }
  }
  return bytes;
}

}  // namespace magist3r
