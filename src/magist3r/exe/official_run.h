// `magist3r run --align magma` (and `--preset official`): the official
// MAGiSt3R reconstruction (official/reconstructor.h) of each agent on its own,
// as the authors' recon.py does, with MAGMA from nn/magma. Writes
// <agent>.tum, <agent>.ply, map.ply (the first agent's cloud: the world frame)
// and run.json (per agent its windows, their placements and the pose graph);
// other agents stay in frames of their own (in_world false): the release has
// no merging across agents.
#pragma once

#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "magist3r/frontend/source_factory.h"
#include "magist3r/io/dataset.h"

namespace magist3r::cli {

struct OfficialRunArgs {
  const Dataset* dataset = nullptr;
  std::vector<std::string> agents;  // empty or {"all"}: every agent
  std::string out;
  PointMapSourceOptions source;
  int stride = 1;  // candidates: every stride-th frame
  // recon.py's select_frames among the candidates; else every candidate is used.
  bool covisibility_selection = true;
  // --preset paper: the paper's numbers (section 4, "Implementation Details")
  // instead of recon.py's: windows of m = 10 every s = 5, retrieval threshold
  // tau_loop = 0.6 (recon.py's salad_thres 0.70).
  bool paper = false;
  bool progress = true;
  std::string magma_weights, magma_config, device = "cpu";
  int threads = 0;
  bool magma_random_weights = false;  // the pipeline's logic only: MAGMA cannot register with them
  bool synthetic_tokens = false;      // for sources without VGGT-Omega and SALAD tokens
  // source.name == "vggt-omega": the release's Backbones (VGGT-Omega and SALAD) on
  // each frame's centre square at `resolution` (recon.py's vggt_resolution).
  std::string vggt_omega_weights, vggt_omega_config, salad_weights, salad_config;
  int resolution = 416;
  nlohmann::json options_json;
};

// Throws magist3r::Error naming the option that is wrong. Returns the agents written.
std::vector<std::string> RunOfficialAgents(const OfficialRunArgs& args);

}  // namespace magist3r::cli
