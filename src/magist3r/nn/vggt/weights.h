// Loading VGGT weights from safetensors into a module (torch; internal).
// Strict: every parameter must be present with its exact shape; tensors the
// model does not have are errors too, except track_head.* (the track head is
// not ported; other networks name their own). F16/BF16/F64 tensors are
// converted to the parameter dtype.
#pragma once

#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include <torch/torch.h>

#include "magist3r/io/safetensors.h"

namespace magist3r::vggt {

// (name, shape) of every parameter, in registration order.
std::vector<std::pair<std::string, std::vector<int64_t>>> ParameterShapes(const torch::nn::Module& module);

// "" when the file holds "aggregator.camera_token"; "w." for a parity-vector
// file ("w.aggregator.camera_token"); throws naming the file otherwise.
std::string DetectWeightPrefix(const SafetensorsFile& file);

// Copies every parameter from `file` (tensor `prefix` + name). Tensors that do
// not start with `prefix` are not looked at. Throws magist3r::Error listing
// the missing, mis-shaped and unexpected tensors; `what` names the network in
// the messages and `help` (if any) ends them (where to get the right file).
// Tensors under an `ignored` prefix (parts of the checkpoint that are not
// ported) are allowed and skipped.
void LoadWeights(torch::nn::Module& module, const SafetensorsFile& file, const std::string& prefix,
                 const std::string& what = "VGGT", const std::string& help = "",
                 const std::vector<std::string>& ignored = {"track_head."});

// Deterministic random values for benchmarks: N(0, 0.02) for weights,
// 0 for biases, 1 for norm weights, 0.01 for layer scales.
void RandomizeWeights(torch::nn::Module& module, uint64_t seed);

}  // namespace magist3r::vggt
