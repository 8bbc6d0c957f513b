#include "magist3r/nn/parity.h"

#include <algorithm>
#include <filesystem>
#include <functional>
#include <map>
#include <set>

#include <torch/torch.h>

#include "magist3r/io/safetensors.h"
#include "magist3r/nn/magma/magma_model.h"
#include "magist3r/nn/salad/salad_model.h"
#include "magist3r/nn/salad/salad_weights.h"
#include "magist3r/nn/torch_runtime.h"
#include "magist3r/nn/vggt/vggt_model.h"
#include "magist3r/nn/vggt/weights.h"
#include "magist3r/nn/vggt_omega/vggt_omega_model.h"
#include "magist3r/util/check.h"

namespace magist3r {
namespace {

using Outputs = std::map<std::string, torch::Tensor>;
// One case: its inputs (name -> CPU float32 tensor) to every output it computes.
using CaseRunner = std::function<Outputs(const std::map<std::string, torch::Tensor>&)>;

const torch::Tensor& Input(const std::map<std::string, torch::Tensor>& in, const std::string& name,
                           const std::string& path) {
  auto it = in.find(name);
  MAGIST3R_REQUIRE(it != in.end(), path, ": a case has no input '", name, "'");
  return it->second;
}

CaseRunner VggtCase(const SafetensorsFile& file, const ParityCheckOptions& o, const torch::Device& device,
                    std::shared_ptr<torch::nn::Module>& keep) {
  auto model = std::make_shared<vggt::VggtModel>(VggtConfig::FromFile(o.config),
                                                 torch::TensorOptions().device(device));
  vggt::LoadWeights(**model, file, vggt::DetectWeightPrefix(file));
  (*model)->eval();
  keep = model->ptr();
  return [model, o, device](const std::map<std::string, torch::Tensor>& in) {
    vggt::ForwardOptions fo;
    fo.keep_all_layers = true;
    // The aggregator under bf16 autocast (heads float32) only when asked.
    fo.cuda_bf16_autocast = o.bf16;
    fo.cpu_bf16_autocast = o.bf16;
    vggt::VggtOutput out = (*model)->forward(Input(in, "images", o.vectors).to(device), fo);
    Outputs r;
    for (std::size_t i = 0; i < out.pose_enc_list.size(); ++i) r["pose_enc_iter" + std::to_string(i)] = out.pose_enc_list[i];
    r["pose_enc"] = out.pose_enc;
    for (const auto& [k, layer] : out.layers) r["aggregator_layer" + std::to_string(k)] = layer;
    r["depth"] = out.depth;
    r["depth_conf"] = out.depth_conf;
    r["world_points"] = out.world_points;
    r["world_points_conf"] = out.world_points_conf;
    r["extrinsic"] = out.extrinsic;
    r["intrinsic"] = out.intrinsic;
    r["points_from_depth"] = vggt::UnprojectDepth(out.depth, out.extrinsic, out.intrinsic);
    return r;
  };
}

CaseRunner VggtOmegaCase(const SafetensorsFile& file, const ParityCheckOptions& o, const torch::Device& device,
                         std::shared_ptr<torch::nn::Module>& keep) {
  auto model = std::make_shared<vggt_omega::VggtOmegaModel>(VggtOmegaConfig::FromFile(o.config),
                                                             torch::TensorOptions().device(device));
  vggt_omega::LoadWeights(**model, file, vggt_omega::DetectWeightPrefix(file));
  (*model)->eval();
  keep = model->ptr();
  return [model, o, device](const std::map<std::string, torch::Tensor>& in) {
    vggt_omega::ForwardOptions fo;
    fo.keep_layers = true;
    fo.cuda_bf16_autocast = o.bf16;
    fo.cpu_bf16_autocast = o.bf16;
    vggt_omega::Output out = (*model)->forward(Input(in, "images", o.vectors).to(device), fo);
    Outputs r;
    r["pose_enc"] = out.pose_enc;
    r["depth"] = out.depth;
    r["depth_conf"] = out.depth_conf;
    r["camera_and_register_tokens"] = out.camera_and_register_tokens;
    r["patch_tokens"] = out.patch_tokens;
    r["extrinsic"] = out.extrinsic;
    r["intrinsic"] = out.intrinsic;
    for (const auto& [k, layer] : out.layers) r["aggregator_layer" + std::to_string(k)] = layer;
    return r;
  };
}

CaseRunner SaladCase(const SafetensorsFile& file, const ParityCheckOptions& o, const torch::Device& device,
                     std::shared_ptr<torch::nn::Module>& keep) {
  const std::string prefix = salad::DetectSaladPrefix(file);
  auto model = std::make_shared<salad::SaladModel>(SaladConfig::FromFile(o.config),
                                                   salad::ReadAggregatorSizes(file, prefix),
                                                   torch::TensorOptions().device(device));
  vggt::LoadWeights(**model, file, prefix, "SALAD");
  (*model)->eval();
  keep = model->ptr();
  return [model, o, device](const std::map<std::string, torch::Tensor>& in) {
    Outputs r;
    salad::SaladOutput out;
    if (in.count("images")) {
      const torch::Tensor x = (*model)->Preprocess(in.at("images").to(device));
      r["preprocessed"] = x;
      out = (*model)->ForwardNormalized(x);
    } else {
      out = (*model)->ForwardNormalized(Input(in, "normalized", o.vectors).to(device));
    }
    r["descriptor"] = out.descriptor;
    r["patch_tokens"] = out.patch_tokens;
    r["cls_token"] = out.cls_token;
    return r;
  };
}

CaseRunner MagmaCase(const SafetensorsFile& file, const ParityCheckOptions& o, const torch::Device& device,
                     std::shared_ptr<torch::nn::Module>& keep) {
  auto model = std::make_shared<magma::MagmaModel>(MagmaConfig::FromFile(o.config),
                                                   torch::TensorOptions().device(device));
  magma::LoadMagmaWeights(**model, file, magma::DetectMagmaPrefix(file));
  (*model)->eval();
  keep = model->ptr();
  return [model, o, device](const std::map<std::string, torch::Tensor>& in) {
    magma::MagmaInputs mi;
    mi.ref_pts = Input(in, "ref_pts", o.vectors).to(device);
    mi.src_pts = Input(in, "src_pts", o.vectors).to(device);
    mi.vggt_tokens = Input(in, "vggt_tokens", o.vectors).to(device);
    mi.pose_tokens = Input(in, "pose_tokens", o.vectors).to(device);
    mi.salad_tokens = Input(in, "salad_tokens", o.vectors).to(device);
    magma::MagmaOutput out = (*model)->forward(mi);
    return Outputs{{"pts3d", out.pts3d}, {"conf", out.conf}, {"pose_enc", out.pose_enc}};
  };
}

}  // namespace

void ParityCheckOptions::Check() const {
  static const std::set<std::string> kNetworks = {"vggt", "vggt-omega", "salad", "magma"};
  MAGIST3R_REQUIRE(kNetworks.count(network), "--network must be vggt, vggt-omega, salad or magma, got \"", network,
                   "\"");
  MAGIST3R_REQUIRE(std::filesystem::exists(vectors), "--vectors: no such file: ", vectors);
  MAGIST3R_REQUIRE(std::filesystem::exists(config), "--config: no such file: ", config);
  MAGIST3R_REQUIRE(num_threads >= 0 && num_threads <= 1024, "--threads must be in [0, 1024], got ", num_threads);
  // The references run SALAD and MAGMA in float32 on every device (the
  // release's recon.py calls no autocast around them).
  MAGIST3R_REQUIRE(!bf16 || network == "vggt" || network == "vggt-omega", "--bf16: the reference runs ", network,
                   " in float32; bf16 autocast is checked for vggt and vggt-omega");
}

std::vector<ParityRow> RunParityCheck(const ParityCheckOptions& options) {
  options.Check();
  const torch::Device device = nn::OpenDevice(options.device, options.num_threads);
  auto file = SafetensorsFile::Open(options.vectors);
  // in.<case>.<input> and out.<case>.<output>, grouped by case.
  std::map<std::string, std::map<std::string, torch::Tensor>> inputs;
  std::map<std::string, std::vector<std::string>> outputs;
  for (const std::string& name : file->Names()) {
    const bool in = name.rfind("in.", 0) == 0, out = name.rfind("out.", 0) == 0;
    if (!in && !out) continue;
    const std::size_t a = name.find('.'), b = name.find('.', a + 1);
    if (b == std::string::npos) continue;
    const std::string c = name.substr(a + 1, b - a - 1), key = name.substr(b + 1);
    if (in) inputs[c][key] = nn::ToFloatTensor(file->Get(name));
    else outputs[c].push_back(key);
  }
  MAGIST3R_REQUIRE(!inputs.empty(), options.vectors, ": no parity case (no tensor named in.<case>.<input>)");

  std::shared_ptr<torch::nn::Module> keep;
  CaseRunner run;
  if (options.network == "vggt") run = VggtCase(*file, options, device, keep);
  else if (options.network == "vggt-omega") run = VggtOmegaCase(*file, options, device, keep);
  else if (options.network == "salad") run = SaladCase(*file, options, device, keep);
  else run = MagmaCase(*file, options, device, keep);

  torch::NoGradGuard no_grad;
  std::vector<ParityRow> rows;
  for (const auto& [c, in] : inputs) {
    const Outputs got = run(in);
    for (const std::string& key : outputs[c]) {
      auto it = got.find(key);
      MAGIST3R_REQUIRE(it != got.end() && it->second.defined(), options.vectors, ": out.", c, ".", key,
                       " is not an output of ", options.network);
      const torch::Tensor want = nn::ToFloatTensor(file->Get("out." + c + "." + key));
      const torch::Tensor& ours = it->second;
      MAGIST3R_REQUIRE(ours.sizes() == want.sizes(), options.vectors, ": out.", c, ".", key, " has shape ",
                       ShapeToString(want.sizes().vec()), ", ", options.network, " computes ",
                       ShapeToString(ours.sizes().vec()));
      ParityRow row;
      row.case_name = c;
      row.output = key;
      row.shape = want.sizes().vec();
      row.max_rel_error = nn::MaxRelativeError(ours, want);
      rows.push_back(row);
    }
  }
  return rows;
}

}  // namespace magist3r
