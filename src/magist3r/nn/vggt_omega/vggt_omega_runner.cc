#include "magist3r/nn/vggt_omega/vggt_omega_runner.h"

#include <cmath>
#include <filesystem>

#include <torch/torch.h>

#include "magist3r/io/safetensors.h"
#include "magist3r/nn/vggt_omega/vggt_omega_model.h"
#include "magist3r/nn/torch_runtime.h"
#include "magist3r/util/check.h"

namespace magist3r {

std::string VggtOmegaWeightsHelp() { return vggt_omega::WeightsHelp(); }

void VggtOmegaRunnerOptions::Check() const {
  MAGIST3R_REQUIRE(random_weights || !weights.empty(), "no VGGT-Omega weights given (option --weights FILE). ",
                   VggtOmegaWeightsHelp());
  MAGIST3R_REQUIRE(!device.empty(), "--device is empty (use \"cpu\" or \"cuda\")");
  MAGIST3R_REQUIRE(frames_chunk_size >= 0, "--frames-chunk must be >= 0, got ", frames_chunk_size);
  MAGIST3R_REQUIRE(attention_chunk_mib > 0 && attention_chunk_mib <= (1 << 20),
                   "--attention-mib must be in [1, 1048576], got ", attention_chunk_mib);
  MAGIST3R_REQUIRE(num_threads >= 0 && num_threads <= 1024, "--threads must be in [0, 1024], got ", num_threads);
}

struct VggtOmegaRunner::Impl {
  VggtOmegaRunnerOptions options;
  VggtOmegaConfig config;
  torch::Device device{torch::kCPU};
  vggt_omega::VggtOmegaModel model{nullptr};
};

VggtOmegaRunner::VggtOmegaRunner() : impl_(std::make_unique<Impl>()) {}
VggtOmegaRunner::~VggtOmegaRunner() = default;

std::unique_ptr<VggtOmegaRunner> VggtOmegaRunner::Create(const VggtOmegaRunnerOptions& options) {
  options.Check();
  std::unique_ptr<VggtOmegaRunner> runner(new VggtOmegaRunner());
  Impl& impl = *runner->impl_;
  impl.options = options;
  impl.config = options.config.empty() ? VggtOmegaConfig{} : VggtOmegaConfig::FromFile(options.config);
  impl.device = nn::OpenDevice(options.device, options.num_threads);
  std::unique_ptr<SafetensorsFile> file;
  if (!options.random_weights) {
    MAGIST3R_REQUIRE(std::filesystem::exists(options.weights), "VGGT-Omega weights file not found: ",
                     options.weights, ". ", VggtOmegaWeightsHelp());
    file = SafetensorsFile::Open(options.weights);
  }
  impl.model = vggt_omega::VggtOmegaModel(impl.config,
                                          torch::TensorOptions().dtype(torch::kFloat32).device(impl.device));
  impl.model->eval();
  if (file) {
    vggt_omega::LoadWeights(*impl.model, *file, vggt_omega::DetectWeightPrefix(*file));
  } else {
    vggt_omega::RandomizeWeights(*impl.model, 0);
  }
  return runner;
}

const VggtOmegaConfig& VggtOmegaRunner::config() const { return impl_->config; }
std::string VggtOmegaRunner::device() const { return impl_->device.str(); }

std::int64_t VggtOmegaRunner::num_parameters() const {
  return nn::NumParameters(*impl_->model);
}

namespace {

VggtTensor ToVggtTensor(const std::string& name, const torch::Tensor& t) {
  torch::Tensor c = t.detach().to(torch::kCPU, torch::kFloat32).contiguous();
  VggtTensor out;
  out.name = name;
  out.shape = c.sizes().vec();
  out.data.assign(c.data_ptr<float>(), c.data_ptr<float>() + c.numel());
  const std::int64_t bad = c.numel() - torch::isfinite(c).sum().item<std::int64_t>();
  MAGIST3R_REQUIRE(bad == 0, "VGGT-Omega produced ", bad, " NaN or infinite values of ", c.numel(), " in its '",
                   name, "' output: the weights do not fit the --config, are damaged, or the input overflows "
                   "the network");
  return out;
}

}  // namespace

std::vector<VggtTensor> VggtOmegaRunner::RunRaw(const std::vector<float>& images, int s, int h, int w, int windows) {
  MAGIST3R_REQUIRE(s > 0 && h > 0 && w > 0 && images.size() == static_cast<std::size_t>(s) * 3 * h * w,
                   "VGGT-Omega input: ", images.size(), " values for ", s, " frames of 3x", h, "x", w);
  MAGIST3R_REQUIRE(windows >= 1 && s % windows == 0, "VGGT-Omega input: ", s, " frames are not ", windows,
                   " windows of equal length");
  const int patch = impl_->config.patch_size;
  MAGIST3R_REQUIRE(h % patch == 0 && w % patch == 0, "VGGT-Omega input: height and width must be multiples of the "
                   "patch size ", patch, ", got ", h, "x", w, " (use --preprocess to bring images to the network's size)");
  for (std::size_t i = 0; i < images.size(); ++i) {
    const float v = images[i];
    if (std::isfinite(v) && v >= -0.01f && v <= 1.01f) continue;
    const std::size_t plane = static_cast<std::size_t>(h) * w;
    ThrowError("VGGT-Omega input images: value ", v, " in frame ", i / (3 * plane), ", channel ", (i / plane) % 3,
               ", pixel (", i % plane % w, ", ", i % plane / w, ") is ",
               std::isfinite(v) ? "outside [0, 1]" : "NaN or infinite", "; images must be scaled to [0, 1]");
  }
  torch::Tensor t =
      nn::ToDevice(torch::from_blob(const_cast<float*>(images.data()), {s, 3, h, w}, torch::kFloat32).clone(),
                   impl_->device);
  vggt_omega::ForwardOptions fo;
  fo.frames_chunk_size = impl_->options.frames_chunk_size;
  fo.attention_chunk_bytes = static_cast<std::int64_t>(impl_->options.attention_chunk_mib) << 20;
  fo.cuda_bf16_autocast = impl_->options.cuda_bf16_autocast;
  fo.windows = windows;
  vggt_omega::Output out = impl_->model->forward(t, fo);
  std::vector<VggtTensor> result;
  if (out.pose_enc.defined()) result.push_back(ToVggtTensor("pose_enc", out.pose_enc));
  if (out.depth.defined()) {
    result.push_back(ToVggtTensor("depth", out.depth));
    result.push_back(ToVggtTensor("depth_conf", out.depth_conf));
  }
  result.push_back(ToVggtTensor("camera_and_register_tokens", out.camera_and_register_tokens));
  result.push_back(ToVggtTensor("patch_tokens", out.patch_tokens));
  if (out.extrinsic.defined()) {
    result.push_back(ToVggtTensor("extrinsic", out.extrinsic));
    result.push_back(ToVggtTensor("intrinsic", out.intrinsic));
  }
  return result;
}

}  // namespace magist3r
