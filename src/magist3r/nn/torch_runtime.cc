#include "magist3r/nn/torch_runtime.h"

#include <filesystem>

#include <algorithm>

#include <ATen/autocast_mode.h>
#include <torch/version.h>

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

torch::Tensor ToDevice(const torch::Tensor& host, const torch::Device& device) {
  if (!device.is_cuda()) return host.to(device);
  return host.pin_memory().to(device, /*non_blocking=*/true);
}

torch::Tensor ToFloatTensor(const TensorView& view) {
  torch::Tensor t = torch::empty(view.shape, torch::kFloat32);
  view.CopyToFloat(t.data_ptr<float>());
  return t;
}

double MaxRelativeError(const torch::Tensor& got, const torch::Tensor& want) {
  const torch::Tensor w = want.to(torch::kCPU, torch::kFloat64);
  const double denom = std::max(w.abs().max().item<double>(), 1e-30);
  return (got.to(torch::kCPU, torch::kFloat64) - w).abs().max().item<double>() / denom;
}

std::int64_t NumParameters(const torch::nn::Module& model) {
  std::int64_t n = 0;
  for (const auto& p : model.parameters()) n += p.numel();
  return n;
}

torch::Tensor FromHost(const std::vector<float>& values, const std::vector<int64_t>& shape,
                       const torch::Device& device) {
  return torch::from_blob(const_cast<float*>(values.data()), shape, torch::kFloat32).to(device).clone();
}

void AddTensor(SafetensorsWriter& writer, const std::string& name, const torch::Tensor& t) {
  const torch::Tensor c = t.detach().to(torch::kCPU, torch::kFloat32).contiguous();
  writer.AddF32(name, c.sizes().vec(), c.data_ptr<float>());
}

void AddModule(SafetensorsWriter& writer, const torch::nn::Module& model, const std::string& prefix) {
  for (const auto& item : model.named_parameters(true)) AddTensor(writer, prefix + item.key(), item.value());
  for (const auto& item : model.named_buffers(true)) AddTensor(writer, prefix + item.key(), item.value());
}

void WriteAtomically(const SafetensorsWriter& writer, const std::string& path) {
  const std::string tmp = path + ".tmp";
  writer.Write(tmp);
  std::filesystem::rename(tmp, path);
}

Bf16Autocast::Bf16Autocast(bool enable, bool cuda) : active_(enable), cuda_(cuda) {
  if (!active_) return;
#if TORCH_VERSION_MAJOR > 2 || (TORCH_VERSION_MAJOR == 2 && TORCH_VERSION_MINOR >= 4)
  const at::DeviceType type = cuda_ ? at::kCUDA : at::kCPU;
  prev_enabled_ = at::autocast::is_autocast_enabled(type);
  prev_dtype_ = at::autocast::get_autocast_dtype(type);
  at::autocast::set_autocast_enabled(type, true);
  at::autocast::set_autocast_dtype(type, at::kBFloat16);
#else
  if (cuda_) {
    prev_enabled_ = at::autocast::is_enabled();
    prev_dtype_ = at::autocast::get_autocast_gpu_dtype();
    at::autocast::set_enabled(true);
    at::autocast::set_autocast_gpu_dtype(at::kBFloat16);
  } else {
    prev_enabled_ = at::autocast::is_cpu_enabled();
    prev_dtype_ = at::autocast::get_autocast_cpu_dtype();
    at::autocast::set_cpu_enabled(true);
    at::autocast::set_autocast_cpu_dtype(at::kBFloat16);
  }
#endif
  at::autocast::increment_nesting();
}

Bf16Autocast::~Bf16Autocast() {
  if (!active_) return;
  if (at::autocast::decrement_nesting() == 0) at::autocast::clear_cache();
#if TORCH_VERSION_MAJOR > 2 || (TORCH_VERSION_MAJOR == 2 && TORCH_VERSION_MINOR >= 4)
  const at::DeviceType type = cuda_ ? at::kCUDA : at::kCPU;
  at::autocast::set_autocast_enabled(type, prev_enabled_);
  at::autocast::set_autocast_dtype(type, prev_dtype_);
#else
  if (cuda_) {
    at::autocast::set_enabled(prev_enabled_);
    at::autocast::set_autocast_gpu_dtype(prev_dtype_);
  } else {
    at::autocast::set_cpu_enabled(prev_enabled_);
    at::autocast::set_autocast_cpu_dtype(prev_dtype_);
  }
#endif
}

}  // namespace magist3r::nn
