#include "magist3r/nn/magma/backbone_tails.h"

#include <filesystem>

#include "magist3r/nn/salad/salad_config.h"
#include "magist3r/nn/salad/salad_runner.h"
#include "magist3r/nn/salad/salad_weights.h"
#include "magist3r/nn/torch_runtime.h"
#include "magist3r/nn/vggt/weights.h"
#include "magist3r/nn/vggt_omega/vggt_omega_config.h"
#include "magist3r/nn/vggt_omega/vggt_omega_runner.h"
#include "magist3r/util/check.h"

namespace magist3r::magma {
namespace {

// Whether `name` lies in one of the blocks `first`.. of the ModuleList `list`.
bool InBlocks(const std::string& name, const std::string& list, int first) {
  if (name.rfind(list, 0) != 0) return false;
  const std::size_t dot = name.find('.', list.size());
  return dot != std::string::npos && std::stoi(name.substr(list.size(), dot - list.size())) >= first;
}

std::unique_ptr<SafetensorsFile> OpenWeights(const std::string& path, const std::string& option,
                                             const std::string& help) {
  MAGIST3R_REQUIRE(std::filesystem::exists(path), option, ": file not found: ", path, ". ", help);
  return SafetensorsFile::Open(path);
}

}  // namespace

BackboneTails::BackboneTails(const MagmaTrainOptions& o, int64_t grid, const torch::Device& device)
    : vggt_blocks_(o.train_vggt_omega_blocks), salad_blocks_(o.train_salad_blocks), grid_(grid) {
  const auto opts = torch::TensorOptions().dtype(torch::kFloat32).device(device);
  if (vggt_blocks_ > 0) {
    auto file = OpenWeights(o.vggt_omega_weights, "--vggt-omega-weights", VggtOmegaWeightsHelp());
    const VggtOmegaConfig c =
        o.vggt_omega_config.empty() ? VggtOmegaConfig{} : VggtOmegaConfig::FromFile(o.vggt_omega_config);
    MAGIST3R_REQUIRE(vggt_blocks_ <= c.depth, "--train-vggt-omega-blocks ", vggt_blocks_,
                     ": VGGT-Omega's aggregator has ", c.depth, " blocks");
    omega_ = vggt_omega::VggtOmegaModel(c, opts);
    vggt_omega::LoadWeights(*omega_, *file, vggt_omega::DetectWeightPrefix(*file));
    const int first = c.depth - vggt_blocks_;
    for (const auto& item : omega_->named_parameters(true)) {
      const std::string& n = item.key();
      if (!InBlocks(n, "aggregator.frame_blocks.", first) && !InBlocks(n, "aggregator.inter_frame_blocks.", first))
        continue;
      item.value().requires_grad_(true);
      params_.emplace_back("vggt_omega." + n, item.value());
    }
  }
  if (salad_blocks_ > 0) {
    auto file = OpenWeights(o.salad_weights, "--salad-weights", SaladWeightsHelp());
    const SaladConfig c = o.salad_config.empty() ? SaladConfig{} : SaladConfig::FromFile(o.salad_config);
    MAGIST3R_REQUIRE(salad_blocks_ <= c.depth, "--train-salad-blocks ", salad_blocks_, ": SALAD's DINOv2 has ",
                     c.depth, " blocks");
    const std::string prefix = salad::DetectSaladPrefix(*file);
    salad_ = salad::SaladModel(c, salad::ReadAggregatorSizes(*file, prefix), opts);
    vggt::LoadWeights(*salad_, *file, prefix, "SALAD", SaladWeightsHelp());
    const int first = c.depth - salad_blocks_;
    for (const auto& item : salad_->named_parameters(true)) {
      const std::string& n = item.key();
      if (!InBlocks(n, "backbone.model.blocks.", first) && n.rfind("backbone.model.norm.", 0) != 0) continue;
      item.value().requires_grad_(true);
      params_.emplace_back("salad." + n, item.value());
    }
  }
}

std::string BackboneTails::Describe() const {
  return StrCat("vggt_omega_blocks=", vggt_blocks_, " salad_blocks=", salad_blocks_);
}

void BackboneTails::Check(const MagmaTrainSample& s) const {
  const std::size_t v = s.num_views();
  if (vggt_blocks_ > 0) {
    const VggtOmegaConfig& c = omega_->config();
    const std::size_t want = v * (c.patch_token_start() + static_cast<std::size_t>(s.patch_h) * s.patch_w) * c.embed_dim;
    MAGIST3R_REQUIRE(s.patch_h > 0 && s.patch_w > 0 && s.vggt_pre_tail.size() == want, s.origin,
                     ": training VGGT-Omega's last blocks needs the tokens that enter them in every sample (prepare "
                     "the samples with the backbones' tail kept); vggt_pre_tail has ",
                     s.vggt_pre_tail.size(), " values for a ", s.patch_h, "x", s.patch_w, " patch grid, expected ",
                     want);
  }
  if (salad_blocks_ > 0) {
    const std::size_t dim = salad_->config.embed_dim;
    const std::size_t want = v * (1 + static_cast<std::size_t>(s.salad_grid_h) * s.salad_grid_w) * dim;
    MAGIST3R_REQUIRE(s.salad_grid_h > 0 && s.salad_grid_w > 0 && s.salad_pre_tail.size() == want, s.origin,
                     ": training SALAD's last blocks needs the tokens that enter them in every sample (prepare the "
                     "samples with the backbones' tail kept); salad_pre_tail has ",
                     s.salad_pre_tail.size(), " values for a ", s.salad_grid_h, "x", s.salad_grid_w,
                     " grid, expected ", want);
  }
}

TailTokens BackboneTails::Forward(const MagmaTrainSample& s) {
  Check(s);
  TailTokens out;
  const int64_t r = s.num_refs, n = s.num_new, v = r + n;
  if (vggt_blocks_ > 0) {
    const VggtOmegaConfig& c = omega_->config();
    const int64_t start = c.patch_token_start(), hw = static_cast<int64_t>(s.patch_h) * s.patch_w;
    const torch::Device dev = omega_->aggregator->camera_token.device();
    const torch::Tensor pre = nn::FromHost(s.vggt_pre_tail, {v, start + hw, c.embed_dim}, dev);
    // The references' pass and the new views' pass, each attending to its own frames.
    std::vector<torch::Tensor> finals;
    for (const auto& [from, count] : {std::pair<int64_t, int64_t>{0, r}, {r, n}})
      finals.push_back(omega_->aggregator->ForwardTail(pre.narrow(0, from, count), s.patch_h, s.patch_w,
                                                       c.depth - vggt_blocks_, chunk_bytes_));
    const torch::Tensor final_tokens = torch::cat(finals, 0);
    out.pose = final_tokens.narrow(1, 0, start);
    out.vggt = TokensToGrid(final_tokens.narrow(1, start, hw), s.patch_h, s.patch_w, grid_);
  }
  if (salad_blocks_ > 0) {
    const int64_t hw = static_cast<int64_t>(s.salad_grid_h) * s.salad_grid_w, dim = salad_->config.embed_dim;
    const torch::Device dev = salad_->backbone->model->cls_token.device();
    vggt::AttentionContext ctx;
    ctx.chunk_bytes = chunk_bytes_;
    const torch::Tensor tokens =
        salad_->backbone->model->ForwardTail(nn::FromHost(s.salad_pre_tail, {v, 1 + hw, dim}, dev), ctx,
                                             salad_->config.depth - salad_blocks_);
    out.salad = TokensToGrid(tokens.narrow(1, 1, hw), s.salad_grid_h, s.salad_grid_w, grid_);
  }
  return out;
}

void BackboneTails::SaveBackbones(const std::string& vggt_omega_path, const std::string& salad_path) const {
  if (vggt_blocks_ > 0) {
    SafetensorsWriter w;
    nn::AddModule(w, *omega_);
    w.SetMetadata("trained_blocks", Describe());
    nn::WriteAtomically(w, vggt_omega_path);
  }
  if (salad_blocks_ > 0) {
    SafetensorsWriter w;
    nn::AddModule(w, *salad_);
    w.SetMetadata("trained_blocks", Describe());
    nn::WriteAtomically(w, salad_path);
  }
}

}  // namespace magist3r::magma
