// The per-agent reconstruction loop (stage 1 of docs/design.md): windows of
// the agent's video -> point-map source -> submap -> merge with the previous
// submap -> agent map. Bad input does not end the run:
//  - a frame that cannot be read is skipped (counted, warned) and its window
//    goes on with the frames that remain;
//  - non-finite values from the source become invalid pixels (warned once);
//  - a failed merge (too few correspondences, large residual) is counted and
//    the new submap starts a new segment instead of corrupting the map.
#pragma once

#include <functional>
#include <string>
#include <vector>

#include "magist3r/alignment/submap_aligner.h"
#include "magist3r/frontend/point_map_source.h"
#include "magist3r/frontend/submap.h"
#include "magist3r/frontend/window.h"
#include "magist3r/map/agent_map.h"
#include "magist3r/util/timer.h"

namespace magist3r {

struct AgentPipelineOptions {
  WindowOptions window;
  SubmapOptions submap;
  AlignerOptions aligner;
  // Intra-agent merge strategy: "overlap" or "ricp".
  std::string aligner_name = "overlap";
  // Draw a progress bar on stderr.
  bool progress = true;

  void Check() const;
};

struct AgentRunStats {
  int frames_total = 0;     // frames of the sequence
  int frames_used = 0;      // frames taken by the windows (after the stride)
  int frames_skipped = 0;   // frames that could not be read
  int windows = 0;
  int submaps = 0;
  int failed_merges = 0;
  int segments = 0;
  std::int64_t non_finite_pixels = 0;
  std::size_t max_submap_bytes = 0;
  std::size_t map_bytes = 0;
  double seconds = 0;       // time spent in Step()
  StageTimes stages;        // "read", "source", "submap", "align", "map"
  std::vector<std::string> warnings;
};

class AgentPipeline {
 public:
  AgentPipeline(const AgentSequence& sequence, PointMapSource& source,
                const AgentPipelineOptions& options);

  // Processes every window.
  void Run();
  // Processes the next window; false when there is none left.
  bool Step();
  int NumWindows() const { return static_cast<int>(windows_.size()); }

  // Called with each submap index right after it entered the map.
  void SetSubmapCallback(std::function<void(const AgentMap&, int)> cb) { callback_ = std::move(cb); }

  const AgentMap& map() const { return map_; }
  AgentMap& mutable_map() { return map_; }
  const AgentRunStats& stats() const { return stats_; }

 private:
  bool StepWindow();

  const AgentSequence& sequence_;
  PointMapSource& source_;
  AgentPipelineOptions options_;
  std::unique_ptr<SubmapAligner> aligner_;
  std::vector<Window> windows_;
  std::size_t next_window_ = 0;
  AgentMap map_;
  AgentRunStats stats_;
  bool warned_non_finite_ = false;
  std::function<void(const AgentMap&, int)> callback_;
};

}  // namespace magist3r
