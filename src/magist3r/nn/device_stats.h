// Peak memory of a torch device for the benchmarks (torch-free API): LibTorch's
// CUDA caching allocator's peak of allocated bytes, as the references' Python
// reads it with torch.cuda.max_memory_allocated(). On the CPU, and in a build
// against a LibTorch without CUDA, there is no such counter: -1 (the
// benchmarks report the process's peak RSS instead).
#pragma once

#include <cstdint>
#include <string>

namespace magist3r {

// Peak bytes allocated on `device` ("cuda", "cuda:N") since the last reset;
// -1 for the CPU or without CUDA.
std::int64_t PeakDeviceMemoryBytes(const std::string& device);
void ResetPeakDeviceMemory(const std::string& device);
// Waits for the device's queued work (timing on CUDA); nothing on the CPU.
void SynchronizeDevice(const std::string& device);
// "LibTorch 1.13.0, CPU" or "LibTorch 2.5.1, CUDA 12.4, NVIDIA H100 80GB HBM3".
std::string TorchBuildDescription(const std::string& device);

}  // namespace magist3r
