// A port against the reference implementation's outputs on a device: the
// network of a parity-vector file (w.<name> weights, in.<case>.<input>,
// out.<case>.<output>, as scripts/make_*_vectors.py write them, on any device
// and under autocast or not) run here on `device`, every output the file holds
// compared. The tests check the shipped vectors on the CPU with their own
// assertions; this is the same comparison as a tool, for the GPU
// (`magist3r parity`, scripts/device_check.sh). Torch-free API.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace magist3r {

struct ParityCheckOptions {
  std::string network;  // "vggt", "vggt-omega", "salad", "magma"
  std::string vectors;  // the vectors file (safetensors)
  std::string config;   // the JSON configuration of its model
  std::string device = "cpu";
  // VGGT and VGGT-Omega: the aggregator under bf16 autocast, heads in float32
  // (the references' mixed precision on CUDA), to compare with vectors the
  // reference wrote under autocast. Off: float32 throughout, on CUDA too.
  bool bf16 = false;
  int num_threads = 0;

  void Check() const;
};

struct ParityRow {
  std::string case_name;  // "case0"
  std::string output;     // "depth"
  std::vector<std::int64_t> shape;
  double max_rel_error = 0;  // max |ours - reference| / max |reference|
};

// Every out.<case>.<output> of the file that this network produces, compared;
// throws magist3r::Error naming the file when it holds no case, a shape
// differs, or an output of the file is not one this network computes.
std::vector<ParityRow> RunParityCheck(const ParityCheckOptions& options);

}  // namespace magist3r
