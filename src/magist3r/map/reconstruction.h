// Reconstructing the agents of a dataset: one AgentPipeline per agent, agents
// processed in parallel (one thread each, up to `threads`), one progress bar
// over all windows, and the outputs a run writes:
//   OUT/<agent>.tum            camera-to-world trajectory of the agent's main
//                              segment (TUM format)
//   OUT/<agent>.segmentK.tum   further segments (after a failed merge), each
//                              in a frame of its own
//   OUT/<agent>.ply            the agent's map (main segment)
//   OUT/map.ply                the map of a single-agent run
//   OUT/run.json               options, per-agent statistics, timings per
//                              stage, frames per second, peak memory
#pragma once

#include <memory>
#include <string>
#include <vector>

#include <nlohmann/json_fwd.hpp>

#include "magist3r/frontend/source_factory.h"
#include "magist3r/map/agent_map.h"
#include "magist3r/map/agent_pipeline.h"

namespace magist3r {

struct RunOptions {
  PointMapSourceOptions source;
  AgentPipelineOptions pipeline;
  // Agents processed at once (<= 0: one per core).
  int threads = 0;
  // Voxel of the exported maps, relative to the first submap's median depth.
  double map_voxel_fraction = 0.005;

  void Check() const;
};

struct AgentResult {
  std::string agent;
  std::unique_ptr<AgentMap> map;
  AgentRunStats stats;
};

struct RunResult {
  std::vector<AgentResult> agents;
  double seconds = 0;
  std::int64_t peak_rss_bytes = 0;
  int TotalFrames() const;
};

// `agents`: names, or {"all"}. Throws naming an unknown agent.
RunResult ReconstructAgents(const Dataset& dataset, const std::vector<std::string>& agents,
                                       const RunOptions& options);

// The export voxel for an agent map (see map_voxel_fraction).
double MapVoxelSize(const AgentMap& map, double map_voxel_fraction);

// Writes the files listed above into `out_dir` (created if needed) and
// returns run.json's content. `options_json` is stored as given.
nlohmann::json WriteRunOutputs(const std::string& out_dir, const RunResult& result,
                               const RunOptions& options,
                               const nlohmann::json& options_json);

// A short human summary (one line per agent plus totals).
std::string RunSummary(const RunResult& result);

}  // namespace magist3r
