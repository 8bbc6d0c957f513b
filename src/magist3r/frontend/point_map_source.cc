#include "magist3r/frontend/point_map_source.h"

#include <cmath>
#include <limits>

#include "magist3r/util/check.h"

namespace magist3r {

const AgentSequence& WindowInput::SequenceOf(std::size_t i) const {
  if (frame_sequences.empty()) {
    MAGIST3R_CHECK(sequence != nullptr, "window input without a sequence");
    return *sequence;
  }
  MAGIST3R_CHECK(i < frame_sequences.size() && frame_sequences[i] != nullptr,
                 "window input: no sequence for frame ", i);
  return *frame_sequences[i];
}

WindowInput ReadJointWindow(const std::vector<std::pair<const AgentSequence*, int>>& frames,
                            bool need_depth, int window_index) {
  MAGIST3R_CHECK(!frames.empty(), "a joint window needs frames");
  WindowInput input;
  input.window_index = window_index;
  for (const auto& [seq, frame] : frames) {
    MAGIST3R_CHECK(seq != nullptr, "joint window frame without a sequence");
    input.frame_sequences.push_back(seq);
    input.frames.push_back(frame);
    input.rgb.push_back(seq->ReadRgb(frame));
    if (need_depth) input.depth.push_back(seq->ReadDepth(frame));
  }
  input.sequence = input.frame_sequences.front();
  return input;
}

std::int64_t SanitizePrediction(FramePrediction& frame) {
  std::int64_t bad = 0;
  const std::size_t n = frame.depth.data.size();
  const float nan = std::numeric_limits<float>::quiet_NaN();
  for (std::size_t i = 0; i < n; ++i) {
    const float d = frame.depth.data[i];
    const float c = i < frame.confidence.data.size() ? frame.confidence.data[i] : 0.f;
    const bool point_bad = i < frame.point_map.size() && !frame.point_map[i].allFinite() && d > 0;
    if (!std::isfinite(d) || !std::isfinite(c) || point_bad) {
      ++bad;
      frame.depth.data[i] = 0.f;
      if (i < frame.confidence.data.size()) frame.confidence.data[i] = 0.f;
      if (i < frame.point_map.size()) frame.point_map[i] = Eigen::Vector3f::Constant(nan);
    }
  }
  return bad;
}

}  // namespace magist3r
