#include "magist3r/nn/salad/salad_runner.h"

#include <algorithm>
#include <filesystem>

#include <torch/torch.h>

#include "magist3r/io/safetensors.h"
#include "magist3r/nn/salad/salad_model.h"
#include "magist3r/nn/salad/salad_weights.h"
#include "magist3r/nn/vggt/weights.h"
#include "magist3r/nn/torch_runtime.h"
#include "magist3r/util/check.h"
#include "magist3r/util/timer.h"

namespace magist3r {

std::string SaladWeightsHelp() {
  return "SALAD weights: the MAGiSt3R release's dino_salad_2048_64.ckpt (or dino_salad.ckpt of the SALAD "
         "release, serizba/salad), converted once with `python3 scripts/convert_salad_checkpoint.py "
         "dino_salad.ckpt dino_salad.safetensors` (needs Python with torch), then --weights "
         "dino_salad.safetensors";
}

void SaladRunnerOptions::Check() const {
  MAGIST3R_REQUIRE(random_weights || !weights.empty(), "no SALAD weights given (option --weights FILE). ",
                   SaladWeightsHelp());
  MAGIST3R_REQUIRE(!device.empty(), "--device is empty (use \"cpu\" or \"cuda\")");
  MAGIST3R_REQUIRE(num_threads >= 0 && num_threads <= 1024, "--threads must be in [0, 1024], got ", num_threads);
  MAGIST3R_REQUIRE(batch_size >= 0 && batch_size <= 4096, "--batch must be in [0, 4096], got ", batch_size);
}

struct SaladRunner::Impl {
  SaladRunnerOptions options;
  SaladConfig config;
  SaladAggregatorSizes sizes;
  torch::Device device{torch::kCPU};
  salad::SaladModel model{nullptr};
};

SaladRunner::SaladRunner() : impl_(std::make_unique<Impl>()) {}
SaladRunner::~SaladRunner() = default;

std::unique_ptr<SaladRunner> SaladRunner::Create(const SaladRunnerOptions& options) {
  options.Check();
  std::unique_ptr<SaladRunner> runner(new SaladRunner());
  Impl& impl = *runner->impl_;
  impl.options = options;
  impl.config = options.config.empty() ? SaladConfig{} : SaladConfig::FromFile(options.config);
  impl.device = nn::OpenDevice(options.device, options.num_threads);

  std::unique_ptr<SafetensorsFile> file;
  std::string prefix;
  if (options.random_weights) {
    impl.sizes = options.random_sizes;
    impl.sizes.num_channels = impl.config.embed_dim;
  } else {
    MAGIST3R_REQUIRE(std::filesystem::exists(options.weights), "SALAD weights file not found: ", options.weights,
                     ". ", SaladWeightsHelp());
    file = SafetensorsFile::Open(options.weights);
    prefix = salad::DetectSaladPrefix(*file);
    impl.sizes = salad::ReadAggregatorSizes(*file, prefix);
    MAGIST3R_REQUIRE(impl.sizes.num_channels == impl.config.embed_dim, options.weights,
                     ": the SALAD aggregator reads ", impl.sizes.num_channels,
                     "-wide tokens but the backbone configuration",
                     options.config.empty() ? std::string(" (default ViT-B/14)") : " (" + options.config + ")",
                     " has embed_dim ", impl.config.embed_dim);
  }
  impl.model =
      salad::SaladModel(impl.config, impl.sizes, torch::TensorOptions().dtype(torch::kFloat32).device(impl.device));
  impl.model->eval();
  if (file) {
    vggt::LoadWeights(*impl.model, *file, prefix, "SALAD", SaladWeightsHelp());
  } else {
    vggt::RandomizeWeights(*impl.model, 0);
    torch::NoGradGuard no_grad;
    impl.model->aggregator->dust_bin.fill_(1.0);
  }
  return runner;
}

SaladResult SaladRunner::Run(const std::vector<float>& images, int num_images, int height, int width) {
  MAGIST3R_REQUIRE(num_images > 0 && height > 0 && width > 0, "SALAD: images must be [N, 3, H, W] with N, H, W > 0, got [",
                   num_images, ", 3, ", height, ", ", width, "]");
  const std::size_t per = static_cast<std::size_t>(3) * height * width;
  MAGIST3R_REQUIRE(images.size() == per * num_images, "SALAD: ", images.size(), " values for [", num_images,
                   ", 3, ", height, ", ", width, "]");
  torch::NoGradGuard no_grad;
  Timer timer;
  const int batch = impl_->options.batch_size > 0 ? impl_->options.batch_size : num_images;
  const torch::Tensor all =
      torch::from_blob(const_cast<float*>(images.data()), {num_images, 3, height, width}, torch::kFloat32);
  std::vector<torch::Tensor> descriptors, tokens;
  int64_t gh = 0, gw = 0;
  for (int start = 0; start < num_images; start += batch) {
    const int count = std::min(batch, num_images - start);
    salad::SaladOutput out = impl_->model->forward(nn::ToDevice(all.narrow(0, start, count), impl_->device));
    descriptors.push_back(out.descriptor.to(torch::kCPU).contiguous());
    tokens.push_back(out.patch_tokens.to(torch::kCPU, torch::kFloat32).contiguous());
    gh = out.grid_h;
    gw = out.grid_w;
  }
  const torch::Tensor d = torch::cat(descriptors, 0).contiguous();
  const torch::Tensor t = torch::cat(tokens, 0).contiguous();
  SaladResult r;
  r.num_images = num_images;
  r.descriptor_dim = static_cast<int>(d.size(1));
  r.grid_h = static_cast<int>(gh);
  r.grid_w = static_cast<int>(gw);
  r.token_dim = static_cast<int>(t.size(2));
  r.descriptor.assign(d.data_ptr<float>(), d.data_ptr<float>() + d.numel());
  r.patch_tokens.assign(t.data_ptr<float>(), t.data_ptr<float>() + t.numel());
  r.seconds = timer.Seconds();
  return r;
}

const SaladConfig& SaladRunner::config() const { return impl_->config; }
const SaladAggregatorSizes& SaladRunner::aggregator_sizes() const { return impl_->sizes; }
std::string SaladRunner::device() const { return impl_->device.str(); }

std::int64_t SaladRunner::num_parameters() const {
  return nn::NumParameters(*impl_->model);
}

}  // namespace magist3r
