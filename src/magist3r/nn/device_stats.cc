#include "magist3r/nn/device_stats.h"

#include <torch/torch.h>
#include <torch/version.h>

#ifdef MAGIST3R_TORCH_CUDA
#include <c10/cuda/CUDACachingAllocator.h>
#include <c10/cuda/CUDAFunctions.h>
#include <cuda_runtime_api.h>
#endif

#include "magist3r/util/check.h"

namespace magist3r {
namespace {

// The CUDA device index of `device`, or -1 for the CPU.
int CudaIndex(const std::string& device) {
  torch::Device d(torch::kCPU);
  try {
    d = torch::Device(device);
  } catch (const std::exception&) {
    ThrowError("--device: unknown torch device \"", device, "\" (use \"cpu\", \"cuda\" or \"cuda:N\")");
  }
  if (!d.is_cuda()) return -1;
  return d.has_index() ? d.index() : 0;
}

}  // namespace

std::int64_t PeakDeviceMemoryBytes(const std::string& device) {
  const int index = CudaIndex(device);
  if (index < 0) return -1;
#ifdef MAGIST3R_TORCH_CUDA
  const auto stats = c10::cuda::CUDACachingAllocator::getDeviceStats(index);
  return stats.allocated_bytes[static_cast<std::size_t>(c10::cuda::CUDACachingAllocator::StatType::AGGREGATE)].peak;
#else
  return -1;
#endif
}

void ResetPeakDeviceMemory(const std::string& device) {
  const int index = CudaIndex(device);
  if (index < 0) return;
#ifdef MAGIST3R_TORCH_CUDA
  c10::cuda::CUDACachingAllocator::resetPeakStats(index);
#endif
}

void SynchronizeDevice(const std::string& device) {
  const int index = CudaIndex(device);
  if (index < 0) return;
#ifdef MAGIST3R_TORCH_CUDA
  c10::cuda::device_synchronize();
#endif
}

std::string TorchBuildDescription(const std::string& device) {
  std::string s = StrCat("LibTorch ", TORCH_VERSION_MAJOR, ".", TORCH_VERSION_MINOR, ".", TORCH_VERSION_PATCH);
#ifdef MAGIST3R_TORCH_CUDA
  const int index = CudaIndex(device);
  if (index >= 0) {
    cudaDeviceProp prop{};
    int runtime = 0;
    cudaRuntimeGetVersion(&runtime);
    if (cudaGetDeviceProperties(&prop, index) == cudaSuccess) {
      return StrCat(s, ", CUDA ", runtime / 1000, ".", (runtime % 1000) / 10, ", ", prop.name);
    }
    return StrCat(s, ", CUDA");
  }
#else
  (void)device;
#endif
  return s + ", CPU";
}

}  // namespace magist3r
