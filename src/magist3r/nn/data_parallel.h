// Data-parallel training across processes with LibTorch's own distributed
// package (c10d): a TCPStore at rank 0's address for the rendezvous and a
// Gloo process group (CPU; NCCL would be the GPU's). Internal to nn/ (torch
// types); the trainers expose it through torch-free options.
//
// Built only where Debian's libgloo-dev provides the Gloo headers that
// c10d's ProcessGroupGloo.hpp includes (scripts/setup.sh installs it);
// elsewhere DataParallelAvailable() is false and a world size above 1 is an
// error that says so.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include <torch/torch.h>

namespace magist3r::nn {

struct DataParallelOptions {
  int world_size = 1;
  int rank = 0;
  // host:port of rank 0, which serves the rendezvous store there.
  std::string master = "127.0.0.1:29500";
  double timeout_seconds = 300;
};

bool DataParallelAvailable();

class DataParallelGroup {
 public:
  // Joins the group (blocks until every rank has joined or the timeout
  // passes; then an error naming the master address).
  explicit DataParallelGroup(const DataParallelOptions& options);
  ~DataParallelGroup();

  int rank() const;
  int world_size() const;
  // Sums each tensor over the ranks, in place (CPU float tensors).
  void AllReduceSum(std::vector<torch::Tensor>& tensors);
  // Rank 0's values, in place, on every rank.
  void Broadcast(std::vector<torch::Tensor>& tensors);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace magist3r::nn
