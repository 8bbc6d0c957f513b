// MAGMA training merges of a generated scene for the tests (header only: the
// test-support library builds without LibTorch; what includes this links
// magist3r_training and magist3r_nn): magma-tiny's sizes, the small random
// VGGT-Omega and SALAD of data/*/parity as token providers, point maps from
// the simulated source, as `magist3r train-magma` prepares them.
#pragma once

#include <string>
#include <vector>

#include "magist3r/frontend/simulated_source.h"
#include "magist3r/io/dataset.h"
#include "magist3r/nn/magma/magma_backbones.h"
#include "magist3r/nn/magma/magma_config.h"
#include "magist3r/official/backbone_features.h"
#include "magist3r/official/point_map_features.h"
#include "magist3r/testing/scene_fixture.h"
#include "magist3r/training/magma_samples.h"

namespace magist3r::testing {

inline std::string SourceData() { return std::string(MAGIST3R_SOURCE_DIR) + "/data/"; }

// The dev backbones at magma-tiny's map and grid sizes.
inline MagmaBackbonesOptions TinyBackbones() {
  const std::string data = SourceData();
  MagmaBackbonesOptions bo;
  bo.vggt_omega_weights = data + "vggt_omega/parity/dev.safetensors";
  bo.vggt_omega_config = data + "vggt_omega/parity/dev.json";
  bo.salad_weights = data + "salad/parity/dev.safetensors";
  bo.salad_config = data + "salad/parity/dev.json";
  const MagmaConfig config = MagmaConfig::FromFile(data + "magma/magma_tiny.json");
  bo.l2w_res = config.l2w_res;
  bo.l2w_grid = config.l2w_grid;
  return bo;
}

// `count` merges of refs + views of agent_0 of a one-room scene (seed 4242,
// 80 frames, 224 px, never used for training), seeded by `seed`.
inline std::vector<MagmaTrainSample> TinyMerges(const MagmaBackbonesOptions& bo, int refs, int views, int count,
                                                std::uint64_t seed) {
  const std::string dir = e2e::GeneratedScene("magma_tiny_scene", 1, 1, 80, 0.5, 4242, 224, 224);
  auto dataset = OpenDataset(dir);
  const AgentSequence& seq = *dataset->agents[0];
  auto backbones = MagmaBackbones::Create(bo);
  SimulatedSourceOptions so;
  so.width = 0;
  SimulatedSource sim(so);
  official::PointMapFeatureSource points(sim, seq, bo.l2w_res, official::TokenSizes{}, false);
  points.LeaveMissingTokensEmpty();
  official::BackbonesFeatureSource tokens(*backbones, seq, 224, bo.l2w_res);
  official::BackboneTokensSource source(points, tokens);
  training::MagmaSampleOptions o;
  o.num_refs = refs;
  o.num_new = views;
  o.res = bo.l2w_res;
  const training::SequenceGroundTruth gt(seq, o.res);
  return training::MakeMagmaSamples(seq, gt, source, o, count, seed);
}

}  // namespace magist3r::testing
