// What every network runner does with LibTorch before and after building its
// model (internal to src/magist3r/nn).
#pragma once

#include <cstdint>
#include <string>

#include <torch/torch.h>

namespace magist3r::nn {

// The torch device named by --device ("cpu", "cuda", "cuda:N"), refused with an
// error naming the option when unknown or when CUDA is asked for and absent;
// sets torch's intra-op threads when num_threads > 0 (--threads).
torch::Device OpenDevice(const std::string& device, int num_threads);

// The number of parameter values of a model.
std::int64_t NumParameters(const torch::nn::Module& model);

}  // namespace magist3r::nn
