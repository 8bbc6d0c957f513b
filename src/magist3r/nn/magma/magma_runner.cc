#include "magist3r/nn/magma/magma_runner.h"

#include <filesystem>

#include <torch/torch.h>

#include "magist3r/io/safetensors.h"
#include "magist3r/nn/magma/magma_model.h"
#include "magist3r/nn/torch_runtime.h"
#include "magist3r/util/check.h"
#include "magist3r/util/timer.h"

namespace magist3r {

std::string MagmaWeightsHelp() {
  return "MAGMA weights: magist3r.pth of the MAGiSt3R release (ZoranGong/magist3r, with vggt_omega_1b_416 and "
         "dino_salad_2048_64), converted once with `python3 scripts/convert_magma_checkpoint.py magist3r.pth "
         "magma.safetensors` (needs Python with torch; the {'model': state_dict} wrapper is unwrapped, enc_blocks.* "
         "are dropped), then --magma-weights magma.safetensors (magist3r run) or --weights (magist3r magma)";
}

void MagmaRunnerOptions::Check() const {
  MAGIST3R_REQUIRE(random_weights || !weights.empty(), "no MAGMA weights given (option --weights FILE). ",
                   MagmaWeightsHelp());
  MAGIST3R_REQUIRE(!device.empty(), "--device is empty (use \"cpu\" or \"cuda\")");
  MAGIST3R_REQUIRE(num_threads >= 0 && num_threads <= 1024, "--threads must be in [0, 1024], got ", num_threads);
}

struct MagmaRunner::Impl {
  MagmaRunnerOptions options;
  MagmaConfig config;
  torch::Device device{torch::kCPU};
  magma::MagmaModel model{nullptr};
};

MagmaRunner::MagmaRunner() : impl_(std::make_unique<Impl>()) {}
MagmaRunner::~MagmaRunner() = default;

std::unique_ptr<MagmaRunner> MagmaRunner::Create(const MagmaRunnerOptions& options) {
  options.Check();
  std::unique_ptr<MagmaRunner> runner(new MagmaRunner());
  Impl& impl = *runner->impl_;
  impl.options = options;
  impl.config = options.config.empty() ? MagmaConfig{} : MagmaConfig::FromFile(options.config);
  impl.device = nn::OpenDevice(options.device, options.num_threads);
  std::unique_ptr<SafetensorsFile> file;
  if (!options.random_weights) {
    MAGIST3R_REQUIRE(std::filesystem::exists(options.weights), "MAGMA weights file not found: ", options.weights,
                     ". ", MagmaWeightsHelp());
    file = SafetensorsFile::Open(options.weights);
  }
  impl.model =
      magma::MagmaModel(impl.config, torch::TensorOptions().dtype(torch::kFloat32).device(impl.device));
  impl.model->eval();
  if (file) {
    magma::LoadMagmaWeights(*impl.model, *file, magma::DetectMagmaPrefix(*file));
  } else {
    magma::RandomizeMagmaWeights(*impl.model, options.seed);
  }
  return runner;
}

MagmaResult MagmaRunner::Run(const MagmaInput& input) {
  const MagmaConfig& c = impl_->config;
  const int64_t r = input.num_refs, s = input.num_new, v = r + s;
  MAGIST3R_REQUIRE(r >= 1 && s >= 1 && v <= 4096, "MAGMA needs 1 or more references and new views (at most 4096 in "
                   "all), got ", r, " and ", s);
  const int64_t res = c.l2w_res, grid = c.num_tokens();
  auto tensor = [&](const std::vector<float>& data, const char* name, std::vector<int64_t> shape) {
    int64_t numel = 1;
    for (int64_t d : shape) numel *= d;
    MAGIST3R_REQUIRE(static_cast<int64_t>(data.size()) == numel, "MAGMA input ", name, ": ", data.size(),
                     " values, expected ", numel);
    return nn::ToDevice(torch::from_blob(const_cast<float*>(data.data()), shape, torch::kFloat32), impl_->device);
  };
  magma::MagmaInputs in;
  in.ref_pts = tensor(input.ref_pts, "ref_pts", {r, res, res, 3});
  in.src_pts = tensor(input.src_pts, "src_pts", {s, res, res, 3});
  in.vggt_tokens = tensor(input.vggt_tokens, "vggt_tokens", {v, grid, c.vggt_dim});
  in.pose_tokens = tensor(input.pose_tokens, "pose_tokens", {v, c.num_pose_tokens, c.vggt_dim});
  in.salad_tokens = tensor(input.salad_tokens, "salad_tokens", {v, grid, c.salad_dim});
  torch::NoGradGuard no_grad;
  Timer timer;
  const magma::MagmaOutput out = impl_->model->forward(in);
  auto flat = [](const torch::Tensor& t) {
    const torch::Tensor cpu = t.to(torch::kCPU, torch::kFloat32).contiguous();
    return std::vector<float>(cpu.data_ptr<float>(), cpu.data_ptr<float>() + cpu.numel());
  };
  MagmaResult result;
  result.num_views = static_cast<int>(v);
  result.res = static_cast<int>(res);
  result.pts3d = flat(out.pts3d);
  result.conf = flat(out.conf);
  result.pose_enc = flat(out.pose_enc);
  result.seconds = timer.Seconds();
  return result;
}

const MagmaConfig& MagmaRunner::config() const { return impl_->config; }
std::string MagmaRunner::device() const { return impl_->device.str(); }
std::int64_t MagmaRunner::num_parameters() const { return nn::NumParameters(*impl_->model); }

}  // namespace magist3r
