#include "magist3r/map/agent_pipeline.h"

#include <algorithm>

#include "magist3r/util/check.h"
#include "magist3r/util/logging.h"
#include "magist3r/util/progress.h"

namespace magist3r {

void AgentPipelineOptions::Check() const {
  window.Check();
  submap.Check();
  aligner.Check();
  MAGIST3R_REQUIRE(aligner_name == "overlap" || aligner_name == "ricp",
                   "unknown intra-agent aligner '", aligner_name,
                   "' (option --align): expected overlap or ricp");
}

AgentPipeline::AgentPipeline(const AgentSequence& sequence, PointMapSource& source,
                             const AgentPipelineOptions& options)
    : sequence_(sequence), source_(source), options_(options), map_(sequence.name()) {
  options_.Check();
  aligner_ = CreateSubmapAligner(options_.aligner_name, options_.aligner);
  stats_.frames_total = sequence.NumFrames();
  windows_ = PlanWindows(sequence.NumFrames(), options_.window);
  for (const Window& w : windows_) stats_.frames_used += static_cast<int>(w.frames.size()) - w.shared_with_previous;
}

void AgentPipeline::Run() {
  ProgressBar bar(sequence_.name(), windows_.size(), options_.progress);
  while (Step()) bar.Tick();
  bar.Finish();
}

bool AgentPipeline::Step() {
  if (next_window_ >= windows_.size()) return false;
  const Timer step_timer;
  const bool more = StepWindow();
  stats_.seconds += step_timer.Seconds();
  return more;
}

bool AgentPipeline::StepWindow() {
  Window window = windows_[next_window_++];
  stats_.windows++;

  // Read the frames; a frame that cannot be read is skipped.
  Timer t;
  WindowInput input;
  input.sequence = &sequence_;
  input.window_index = window.index;
  const bool need_depth = source_.NeedsDepth();
  MAGIST3R_REQUIRE(!need_depth || sequence_.HasDepth(), "source '", source_.name(),
                   "' needs depth, but agent '", sequence_.name(), "' has no depth frames");
  std::vector<int> kept;
  for (int f : window.frames) {
    try {
      RgbImage rgb = sequence_.ReadRgb(f);
      DepthImage depth;
      if (need_depth) depth = sequence_.ReadDepth(f);
      input.rgb.push_back(std::move(rgb));
      if (need_depth) input.depth.push_back(std::move(depth));
      kept.push_back(f);
    } catch (const Error& e) {
      stats_.frames_skipped++;
      const std::string msg = StrCat("skipped frame ", f, " of agent ", sequence_.name(), ": ", e.what());
      MAGIST3R_LOG(WARNING) << msg;
      stats_.warnings.push_back(msg);
    }
  }
  stats_.stages.Add("read", t.Seconds());
  if (kept.size() < 2) {
    const std::string msg = StrCat("window ", window.index, " of agent ", sequence_.name(),
                                   " has fewer than 2 readable frames; skipped");
    MAGIST3R_LOG(WARNING) << msg;
    stats_.warnings.push_back(msg);
    return true;
  }
  if (kept.size() != window.frames.size()) {
    const int key = window.frames[window.keyframe];
    const int shared_before = window.shared_with_previous;
    int shared_kept = 0;
    for (int i = 0; i < shared_before; ++i)
      if (std::find(kept.begin(), kept.end(), window.frames[i]) != kept.end()) ++shared_kept;
    window.frames = kept;
    window.shared_with_previous = shared_kept;
    auto it = std::find(kept.begin(), kept.end(), key);
    window.keyframe = it != kept.end() ? static_cast<int>(it - kept.begin())
                                       : static_cast<int>(kept.size()) / 2;
  }
  input.frames = window.frames;

  t.Restart();
  WindowPrediction prediction = source_.Predict(input);
  MAGIST3R_CHECK(prediction.frames.size() == input.frames.size(), "source ", source_.name(),
                 " returned ", prediction.frames.size(), " frames for ", input.frames.size());
  std::int64_t bad = prediction.non_finite_pixels;
  for (FramePrediction& f : prediction.frames) bad += SanitizePrediction(f);
  stats_.non_finite_pixels += bad;
  if (bad > 0 && !warned_non_finite_) {
    warned_non_finite_ = true;
    const std::string msg = StrCat("source '", source_.name(), "' returned non-finite values (",
                                   bad, " pixels in window ", window.index, " of agent ",
                                   sequence_.name(), "); those pixels are skipped");
    MAGIST3R_LOG(WARNING) << msg;
    stats_.warnings.push_back(msg);
  }
  stats_.stages.Add("source", t.Seconds());

  // Dense data to keep: frames shared with the previous and the next window.
  t.Restart();
  std::vector<int> keep(window.frames.begin(), window.frames.begin() + window.shared_with_previous);
  const int overlap = options_.window.overlap;
  for (int i = std::max(0, static_cast<int>(window.frames.size()) - overlap);
       i < static_cast<int>(window.frames.size()); ++i)
    keep.push_back(window.frames[i]);
  Submap submap = BuildSubmap(std::move(prediction), window, sequence_, keep, options_.submap,
                              map_.NumSubmaps());
  stats_.stages.Add("submap", t.Seconds());

  // Merge with the previous submap.
  t.Restart();
  Sim3d world_from_submap;
  int segment = map_.NumSegments();  // new segment unless the merge succeeds
  if (map_.NumSubmaps() > 0) {
    const int prev = map_.NumSubmaps() - 1;
    const SubmapAlignment a = aligner_->Align(map_.submap(prev), submap);
    if (a.success) {
      world_from_submap = map_.WorldFromSubmap(prev) * a.target_from_source;
      segment = map_.Segment(prev);
      map_.AddEdge({prev, prev + 1, a.target_from_source, a.information});
    } else {
      stats_.failed_merges++;
      const std::string msg = StrCat("merge of window ", window.index, " into agent ",
                                     sequence_.name(), "'s map failed (", a.failure,
                                     "); it starts segment ", segment);
      MAGIST3R_LOG(WARNING) << msg;
      stats_.warnings.push_back(msg);
    }
    // The previous submap's trailing frames are no longer needed densely
    // (its keyframe stays for retrieval).
    map_.mutable_submap(prev).DropDenseExceptKeyframe();
  }
  stats_.stages.Add("align", t.Seconds());

  t.Restart();
  stats_.max_submap_bytes = std::max(stats_.max_submap_bytes, submap.MemoryBytes());
  const int index = map_.AddSubmap(std::move(submap), world_from_submap, segment);
  stats_.submaps = map_.NumSubmaps();
  stats_.segments = map_.NumSegments();
  stats_.map_bytes = map_.MemoryBytes();
  stats_.stages.Add("map", t.Seconds());
  if (callback_) callback_(map_, index);
  return true;
}

}  // namespace magist3r
