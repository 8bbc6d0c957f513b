#include "magist3r/nn/data_parallel.h"

#include <chrono>
#include <cmath>

#include "magist3r/util/check.h"

#ifdef MAGIST3R_HAVE_GLOO
#include <torch/csrc/distributed/c10d/ProcessGroupGloo.hpp>
#include <torch/csrc/distributed/c10d/TCPStore.hpp>
#endif

namespace magist3r::nn {

namespace {

struct HostPort {
  std::string host;
  int port = 0;
};

HostPort ParseMaster(const std::string& master) {
  const std::size_t colon = master.rfind(':');
  MAGIST3R_REQUIRE(colon != std::string::npos && colon > 0 && colon + 1 < master.size(),
                   "--master: expected HOST:PORT (rank 0's address), got '", master, "'");
  HostPort out;
  out.host = master.substr(0, colon);
  if (out.host.size() > 2 && out.host.front() == '[' && out.host.back() == ']')
    out.host = out.host.substr(1, out.host.size() - 2);
  std::size_t used = 0;
  try {
    out.port = std::stoi(master.substr(colon + 1), &used);
  } catch (const std::exception&) {
    used = 0;
  }
  MAGIST3R_REQUIRE(used == master.size() - colon - 1 && out.port >= 1 && out.port <= 65535, "--master: port in '",
                   master, "' must be a number in [1, 65535]");
  return out;
}

void CheckOptions(const DataParallelOptions& o) {
  MAGIST3R_REQUIRE(o.world_size >= 1 && o.world_size <= 1024, "--world-size must be in [1, 1024], got ",
                   o.world_size);
  MAGIST3R_REQUIRE(o.rank >= 0 && o.rank < o.world_size, "--rank must be in [0, --world-size ", o.world_size,
                   "), got ", o.rank);
  MAGIST3R_REQUIRE(std::isfinite(o.timeout_seconds) && o.timeout_seconds > 0,
                   "--dist-timeout must be > 0 seconds, got ", o.timeout_seconds);
  ParseMaster(o.master);
}

}  // namespace

bool DataParallelAvailable() {
#ifdef MAGIST3R_HAVE_GLOO
  return true;
#else
  return false;
#endif
}

#ifdef MAGIST3R_HAVE_GLOO

struct DataParallelGroup::Impl {
  DataParallelOptions options;
  c10::intrusive_ptr<c10d::ProcessGroupGloo> group;
};

DataParallelGroup::DataParallelGroup(const DataParallelOptions& options) : impl_(std::make_unique<Impl>()) {
  CheckOptions(options);
  impl_->options = options;
  const HostPort master = ParseMaster(options.master);
  const auto timeout = std::chrono::milliseconds(static_cast<long long>(options.timeout_seconds * 1000));
  try {
    c10d::TCPStoreOptions so;
    so.port = static_cast<std::uint16_t>(master.port);
    so.isServer = options.rank == 0;
    so.numWorkers = static_cast<std::size_t>(options.world_size);
    so.waitWorkers = true;
    so.timeout = timeout;
    auto store = c10::make_intrusive<c10d::TCPStore>(master.host, so);
    auto go = c10d::ProcessGroupGloo::Options::create(timeout);
    // A loopback master: every rank on this machine, Gloo on loopback too;
    // otherwise this machine's own hostname's address.
    const bool loopback = master.host == "127.0.0.1" || master.host == "localhost" || master.host == "::1";
    go->devices.push_back(loopback ? c10d::ProcessGroupGloo::createDeviceForHostname("127.0.0.1")
                                   : c10d::ProcessGroupGloo::createDefaultDevice());
    impl_->group = c10::make_intrusive<c10d::ProcessGroupGloo>(store, options.rank, options.world_size, go);
  } catch (const Error&) {
    throw;
  } catch (const std::exception& e) {
    ThrowError("data-parallel training: rank ", options.rank, " of ", options.world_size,
               " could not join the group at --master ", options.master, ": ", e.what());
  }
}

DataParallelGroup::~DataParallelGroup() = default;

int DataParallelGroup::rank() const { return impl_->options.rank; }
int DataParallelGroup::world_size() const { return impl_->options.world_size; }

namespace {

// The tensors (CPU, one type) as one contiguous tensor (Gloo reduces one tensor per
// call on the CPU), and back.
torch::Tensor Flatten(const std::vector<torch::Tensor>& tensors) {
  std::vector<torch::Tensor> flat;
  flat.reserve(tensors.size());
  for (const torch::Tensor& t : tensors) {
    MAGIST3R_CHECK(t.device().is_cpu() && t.scalar_type() == tensors[0].scalar_type(),
                   "DataParallelGroup: CPU tensors of one type");
    flat.push_back(t.detach().reshape({-1}));
  }
  return torch::cat(flat).contiguous();
}

void Unflatten(const torch::Tensor& flat, std::vector<torch::Tensor>& tensors) {
  torch::NoGradGuard no_grad;
  int64_t offset = 0;
  for (torch::Tensor& t : tensors) {
    const int64_t n = t.numel();
    t.copy_(flat.slice(0, offset, offset + n).view(t.sizes()).to(t.dtype()));
    offset += n;
  }
}

// One collective on the tensors flattened into one, written back in place.
template <typename Collective>
void Run(std::vector<torch::Tensor>& tensors, int rank, const char* name, Collective collective) {
  if (tensors.empty()) return;
  std::vector<torch::Tensor> flat = {Flatten(tensors)};
  try {
    collective(flat)->wait();
  } catch (const std::exception& e) {
    ThrowError("data-parallel training: rank ", rank, ": ", name, " failed (another rank gone?): ", e.what());
  }
  Unflatten(flat[0], tensors);
}

}  // namespace

void DataParallelGroup::AllReduceSum(std::vector<torch::Tensor>& tensors) {
  Run(tensors, rank(), "all-reduce", [&](std::vector<torch::Tensor>& t) { return impl_->group->allreduce(t); });
}

void DataParallelGroup::Broadcast(std::vector<torch::Tensor>& tensors) {
  Run(tensors, rank(), "broadcast", [&](std::vector<torch::Tensor>& t) { return impl_->group->broadcast(t); });
}

#else  // no Gloo

struct DataParallelGroup::Impl {
  DataParallelOptions options;
};

DataParallelGroup::DataParallelGroup(const DataParallelOptions& options) : impl_(std::make_unique<Impl>()) {
  CheckOptions(options);
  impl_->options = options;
  MAGIST3R_REQUIRE(options.world_size == 1, "--world-size ", options.world_size,
                   ": this binary was built without c10d Gloo (install libgloo-dev and rebuild), so it trains in "
                   "one process only");
}

DataParallelGroup::~DataParallelGroup() = default;
int DataParallelGroup::rank() const { return impl_->options.rank; }
int DataParallelGroup::world_size() const { return impl_->options.world_size; }
void DataParallelGroup::AllReduceSum(std::vector<torch::Tensor>&) {}
void DataParallelGroup::Broadcast(std::vector<torch::Tensor>&) {}

#endif

}  // namespace magist3r::nn
