#include "magist3r/nn/torch_runtime.h"

#include "magist3r/util/check.h"

namespace magist3r::nn {

torch::Device OpenDevice(const std::string& device, int num_threads) {
  torch::Device d(torch::kCPU);
  try {
    d = torch::Device(device);
  } catch (const std::exception&) {
    ThrowError("--device: unknown torch device \"", device, "\" (use \"cpu\", \"cuda\" or \"cuda:N\")");
  }
  MAGIST3R_REQUIRE(!d.is_cuda() || torch::cuda::is_available(), "--device is \"", device,
                   "\" but this LibTorch build has no usable CUDA device");
  if (num_threads > 0) torch::set_num_threads(num_threads);
  return d;
}

std::int64_t NumParameters(const torch::nn::Module& model) {
  std::int64_t n = 0;
  for (const auto& p : model.parameters()) n += p.numel();
  return n;
}

}  // namespace magist3r::nn
