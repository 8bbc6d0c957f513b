// What every network runner does with LibTorch before and after building its
// model (internal to src/magist3r/nn).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <torch/torch.h>

#include "magist3r/io/safetensors.h"

namespace magist3r::nn {

// A safetensors tensor as a float32 CPU tensor (any floating or integer dtype).
torch::Tensor ToFloatTensor(const TensorView& view);

// max |got - want| / max |want| in float64: the error measure of every parity
// bound (the tests and `magist3r parity`).
double MaxRelativeError(const torch::Tensor& got, const torch::Tensor& want);

// The torch device named by --device ("cpu", "cuda", "cuda:N"), refused with an
// error naming the option when unknown or when CUDA is asked for and absent;
// sets torch's intra-op threads when num_threads > 0 (--threads).
torch::Device OpenDevice(const std::string& device, int num_threads);

// A host tensor on `device`: on CUDA through pinned memory with an
// asynchronous copy (the window's work is queued behind it, no host wait); on
// the CPU the tensor itself. `host` may wrap memory the caller owns
// (from_blob): the pinned copy is made before this returns.
torch::Tensor ToDevice(const torch::Tensor& host, const torch::Device& device);

// A copy of host floats as a float32 tensor of `shape` on `device`.
torch::Tensor FromHost(const std::vector<float>& values, const std::vector<int64_t>& shape,
                       const torch::Device& device);

// The number of parameter values of a model.
std::int64_t NumParameters(const torch::nn::Module& model);

// `t` as float32 under `name` (copied to the host).
void AddTensor(SafetensorsWriter& writer, const std::string& name, const torch::Tensor& t);
// Every parameter and buffer of `model` under prefix + its state_dict name.
void AddModule(SafetensorsWriter& writer, const torch::nn::Module& model, const std::string& prefix = "");
// Written next to `path` and renamed: a crash leaves an older file whole.
void WriteAtomically(const SafetensorsWriter& writer, const std::string& path);

// LibTorch's autocast in bfloat16 for the scope, on the CPU or on CUDA (the
// previous state restored at the end); nothing when `enable` is false. Uses
// the API of the LibTorch it is built against (1.13: per-device functions;
// 2.4 and later: by device type).
class Bf16Autocast {
 public:
  Bf16Autocast(bool enable, bool cuda);
  ~Bf16Autocast();
  Bf16Autocast(const Bf16Autocast&) = delete;
  Bf16Autocast& operator=(const Bf16Autocast&) = delete;

 private:
  bool active_, cuda_;
  bool prev_enabled_ = false;
  at::ScalarType prev_dtype_ = at::kBFloat16;
};

}  // namespace magist3r::nn
