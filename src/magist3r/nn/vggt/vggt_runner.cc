#include "magist3r/nn/vggt/vggt_runner.h"

#include <cmath>
#include <filesystem>

#include <torch/torch.h>

#include "magist3r/io/safetensors.h"
#include "magist3r/nn/vggt/vggt_model.h"
#include "magist3r/nn/vggt/weights.h"
#include "magist3r/nn/torch_runtime.h"
#include "magist3r/util/check.h"
#include "magist3r/util/logging.h"
#include "magist3r/util/timer.h"

namespace magist3r {

std::string VggtWeightsHelp() {
  return "VGGT needs the released weights as safetensors: download model.pt of facebook/VGGT-1B from "
         "Hugging Face (https://huggingface.co/facebook/VGGT-1B/resolve/main/model.pt) and convert it "
         "with `python3 scripts/convert_vggt_checkpoint.py model.pt vggt_1b.safetensors` "
         "(needs Python with torch), then pass --weights vggt_1b.safetensors";
}

void VggtRunnerOptions::Check() const {
  MAGIST3R_REQUIRE(random_weights || !weights.empty(), "no VGGT weights given (option --weights FILE). ",
                   VggtWeightsHelp());
  MAGIST3R_REQUIRE(!device.empty(), "--device is empty (use \"cpu\" or \"cuda\")");
  MAGIST3R_REQUIRE(frames_chunk_size >= 0, "--frames-chunk must be >= 0, got ", frames_chunk_size);
  MAGIST3R_REQUIRE(attention_chunk_mib > 0 && attention_chunk_mib <= (1 << 20), "--attention-mib must be in [1, 1048576], got ", attention_chunk_mib);
  MAGIST3R_REQUIRE(num_threads >= 0 && num_threads <= 1024, "--threads must be in [0, 1024], got ", num_threads);
}

struct VggtRunner::Impl {
  VggtRunnerOptions options;
  VggtConfig config;
  torch::Device device{torch::kCPU};
  vggt::VggtModel model{nullptr};

  vggt::VggtOutput Run(const torch::Tensor& images) {
    vggt::ForwardOptions fo;
    fo.frames_chunk_size = options.frames_chunk_size;
    fo.attention_chunk_bytes = static_cast<int64_t>(options.attention_chunk_mib) << 20;
    fo.cuda_bf16_autocast = options.cuda_bf16_autocast;
    return model->forward(nn::ToDevice(images, device), fo);
  }
};

VggtRunner::VggtRunner() : impl_(std::make_unique<Impl>()) {}
VggtRunner::~VggtRunner() = default;

std::unique_ptr<VggtRunner> VggtRunner::Create(const VggtRunnerOptions& options) {
  options.Check();
  std::unique_ptr<VggtRunner> runner(new VggtRunner());
  Impl& impl = *runner->impl_;
  impl.options = options;
  impl.config = options.config.empty() ? VggtConfig{} : VggtConfig::FromFile(options.config);
  impl.device = nn::OpenDevice(options.device, options.num_threads);

  std::unique_ptr<SafetensorsFile> file;
  if (!options.random_weights) {
    MAGIST3R_REQUIRE(std::filesystem::exists(options.weights), "VGGT weights file not found: ",
                     options.weights, ". ", VggtWeightsHelp());
    file = SafetensorsFile::Open(options.weights);
  }
  // Built on the meta device first would save nothing here: the parameters are
  // uninitialised (at::empty) until loaded.
  impl.model = vggt::VggtModel(impl.config, torch::TensorOptions().dtype(torch::kFloat32).device(impl.device));
  impl.model->eval();
  if (file) {
    vggt::LoadWeights(*impl.model, *file, vggt::DetectWeightPrefix(*file));
    if (impl.config.enable_track) {
      MAGIST3R_LOG(INFO) << "VGGT: the track head is not ported; its tensors in " << options.weights
                         << " are ignored";
    }
  } else {
    vggt::RandomizeWeights(*impl.model, 0);
  }
  return runner;
}

const VggtConfig& VggtRunner::config() const { return impl_->config; }
const VggtRunnerOptions& VggtRunner::options() const { return impl_->options; }
std::string VggtRunner::device() const { return impl_->device.str(); }

std::int64_t VggtRunner::num_parameters() const {
  return nn::NumParameters(*impl_->model);
}

namespace {

VggtTensor ToVggtTensor(const std::string& name, const torch::Tensor& t) {
  torch::Tensor c = t.detach().to(torch::kCPU, torch::kFloat32).contiguous();
  VggtTensor out;
  out.name = name;
  out.shape = c.sizes().vec();
  out.data.assign(c.data_ptr<float>(), c.data_ptr<float>() + c.numel());
  return out;
}

torch::Tensor ImagesTensor(const std::vector<float>& images, int s, int h, int w) {
  MAGIST3R_REQUIRE(s > 0 && h > 0 && w > 0 &&
                       images.size() == static_cast<std::size_t>(s) * 3 * h * w,
                   "VGGT input: ", images.size(), " values for ", s, " frames of 3x", h, "x", w);
  // Images are in [0, 1]; NaN, infinite or huge values would make the
  // network's output NaN, so they are refused here with the position.
  constexpr float kLo = -0.01f, kHi = 1.01f;
  for (std::size_t i = 0; i < images.size(); ++i) {
    const float v = images[i];
    if (std::isfinite(v) && v >= kLo && v <= kHi) continue;
    std::size_t bad = 0;
    for (float x : images) bad += !(std::isfinite(x) && x >= kLo && x <= kHi);
    const std::size_t plane = static_cast<std::size_t>(h) * w;
    ThrowError("VGGT input images: ", bad, " of ", images.size(), " values are ",
               std::isfinite(v) ? "outside [0, 1]" : "NaN or infinite", " (first: ", v, " in frame ",
               i / (3 * plane), ", channel ", (i / plane) % 3, ", pixel (", i % plane % w, ", ",
               i % plane / w, ")); images must be scaled to [0, 1]");
  }
  return torch::from_blob(const_cast<float*>(images.data()), {s, 3, h, w}, torch::kFloat32).clone();
}

// Non-finite network output (bad weights, or values that overflow inside the
// network) is stopped here, naming the output, instead of flowing into the map.
void RequireFiniteOutput(const torch::Tensor& t, const char* name, const std::string& weights) {
  const torch::Tensor c = t.detach().to(torch::kCPU, torch::kFloat32);
  const std::int64_t bad = c.numel() - torch::isfinite(c).sum().item<std::int64_t>();
  MAGIST3R_REQUIRE(bad == 0, "VGGT produced ", bad, " NaN or infinite values of ", c.numel(), " in its '",
                   name, "' output (weights ", weights.empty() ? std::string("random") : weights,
                   "): the weights do not fit the --vggt-config/--config, are damaged, or the input "
                   "images overflow the network");
}

void RequireFinite(const vggt::VggtOutput& out, const std::string& weights) {
  RequireFiniteOutput(out.pose_enc, "pose_enc", weights);
  RequireFiniteOutput(out.depth, "depth", weights);
  RequireFiniteOutput(out.depth_conf, "depth_conf", weights);
  RequireFiniteOutput(out.world_points, "world_points", weights);
  RequireFiniteOutput(out.world_points_conf, "world_points_conf", weights);
  RequireFiniteOutput(out.extrinsic, "extrinsic", weights);
  RequireFiniteOutput(out.intrinsic, "intrinsic", weights);
}

}  // namespace

std::vector<VggtTensor> VggtRunner::RunRaw(const std::vector<float>& images, int s, int h, int w) {
  vggt::VggtOutput out = impl_->Run(ImagesTensor(images, s, h, w));
  // Random weights (benchmarks) give a field of view of ~0 and infinite
  // intrinsics; only real weights are held to finite output.
  if (!impl_->options.random_weights) RequireFinite(out, impl_->options.weights);
  return {ToVggtTensor("pose_enc", out.pose_enc),
          ToVggtTensor("depth", out.depth),
          ToVggtTensor("depth_conf", out.depth_conf),
          ToVggtTensor("world_points", out.world_points),
          ToVggtTensor("world_points_conf", out.world_points_conf),
          ToVggtTensor("extrinsic", out.extrinsic),
          ToVggtTensor("intrinsic", out.intrinsic)};
}

VggtPrediction VggtRunner::Predict(const std::vector<RgbImage>& frames) {
  return Predict(PreprocessBatchForVggt(frames, impl_->options.preprocess_mode));
}

VggtPrediction VggtRunner::Predict(const VggtInputBatch& batch) {
  const int s = batch.frames, h = batch.height, w = batch.width;
  Timer timer;
  vggt::VggtOutput out = impl_->Run(ImagesTensor(batch.data, s, h, w));
  // Random weights (benchmarks) give a field of view of ~0 and infinite
  // intrinsics; only real weights are held to finite output.
  if (!impl_->options.random_weights) RequireFinite(out, impl_->options.weights);
  VggtPrediction pred;
  auto cpu = [](const torch::Tensor& t) { return t.detach().to(torch::kCPU, torch::kFloat32).contiguous(); };
  const torch::Tensor depth = cpu(out.depth), depth_conf = cpu(out.depth_conf);
  const torch::Tensor points = cpu(out.world_points), points_conf = cpu(out.world_points_conf);
  const torch::Tensor pose = cpu(out.pose_enc).to(torch::kFloat64);
  const torch::Tensor extrinsic = cpu(out.extrinsic).to(torch::kFloat64);
  const torch::Tensor intrinsic = cpu(out.intrinsic).to(torch::kFloat64);
  const std::size_t plane = static_cast<std::size_t>(h) * w;
  for (int i = 0; i < s; ++i) {
    VggtFrame f;
    f.width = w;
    f.height = h;
    f.image = RgbImage(w, h, 3);
    for (std::size_t p = 0; p < plane; ++p)
      for (int b = 0; b < 3; ++b)
        f.image.data[3 * p + b] = static_cast<std::uint8_t>(
            std::lround(std::clamp(batch.data[(static_cast<std::size_t>(i) * 3 + b) * plane + p], 0.0f, 1.0f) * 255));
    f.depth = DepthImage(w, h);
    f.depth_confidence = ConfidenceImage(w, h);
    f.world_points_confidence = ConfidenceImage(w, h);
    std::copy_n(depth[i].data_ptr<float>(), plane, f.depth.data.data());
    std::copy_n(depth_conf[i].data_ptr<float>(), plane, f.depth_confidence.data.data());
    std::copy_n(points_conf[i].data_ptr<float>(), plane, f.world_points_confidence.data.data());
    const float* pts = points[i].data_ptr<float>();
    f.world_points.resize(plane);
    for (std::size_t p = 0; p < plane; ++p) f.world_points[p] = Eigen::Vector3f(pts[3 * p], pts[3 * p + 1], pts[3 * p + 2]);
    const double* pe = pose[i].data_ptr<double>();
    std::copy_n(pe, 9, f.pose_encoding.begin());
    const double* k = intrinsic[i].data_ptr<double>();
    f.camera = PinholeCamera(k[0], k[4], k[2], k[5], w, h);
    const double* e = extrinsic[i].data_ptr<double>();
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 4; ++c) f.extrinsic(r, c) = e[r * 4 + c];
    f.cam_from_world = Rigid3d(Eigen::Quaterniond(pe[6], pe[3], pe[4], pe[5]), Eigen::Vector3d(pe[0], pe[1], pe[2]));
    pred.frames.push_back(std::move(f));
  }
  if (impl_->options.keep_tokens) {
    const torch::Tensor& last = out.layers.at(impl_->config.depth - 1);
    pred.tokens.push_back(ToVggtTensor("camera_tokens", last.select(1, 0)));
    pred.tokens.push_back(
        ToVggtTensor("patch_tokens", last.narrow(1, out.patch_start_idx, last.size(1) - out.patch_start_idx)));
  }
  pred.seconds = timer.Seconds();
  return pred;
}

}  // namespace magist3r
