#include "magist3r/nn/vggt/weights.h"

#include <map>
#include <set>
#include <sstream>

#include "magist3r/util/check.h"

namespace magist3r::vggt {
namespace {

bool EndsWith(const std::string& s, const std::string& suffix) {
  return s.size() >= suffix.size() && s.compare(s.size() - suffix.size(), suffix.size(), suffix) == 0;
}

void AppendList(std::ostringstream& os, const char* title, const std::vector<std::string>& items) {
  if (items.empty()) return;
  constexpr std::size_t kMax = 40;
  os << "\n  " << title << " (" << items.size() << "):";
  for (std::size_t i = 0; i < items.size() && i < kMax; ++i) os << "\n    " << items[i];
  if (items.size() > kMax) os << "\n    ... and " << items.size() - kMax << " more";
}

}  // namespace

std::vector<std::pair<std::string, std::vector<int64_t>>> ParameterShapes(const torch::nn::Module& module) {
  std::vector<std::pair<std::string, std::vector<int64_t>>> out;
  for (const auto& item : module.named_parameters(/*recurse=*/true)) {
    out.emplace_back(item.key(), item.value().sizes().vec());
  }
  return out;
}

std::string DetectWeightPrefix(const SafetensorsFile& file) {
  if (file.Contains("aggregator.camera_token")) return "";
  if (file.Contains("w.aggregator.camera_token")) return "w.";
  ThrowError(file.path(),
             " does not look like VGGT weights: no tensor 'aggregator.camera_token' (nor "
             "'w.aggregator.camera_token'). Convert the released model.pt with "
             "scripts/convert_vggt_checkpoint.py");
}

void LoadWeights(torch::nn::Module& module, const SafetensorsFile& file, const std::string& prefix,
                 const std::string& what, const std::string& help, const std::vector<std::string>& ignored) {
  torch::NoGradGuard no_grad;
  // The state_dict: parameters, then buffers (every buffer of the ported
  // networks is a persistent one, e.g. VGGT-Omega's bias masks).
  std::vector<std::pair<std::string, torch::Tensor>> params;
  for (auto& item : module.named_parameters(/*recurse=*/true)) params.emplace_back(item.key(), item.value());
  for (auto& item : module.named_buffers(/*recurse=*/true)) params.emplace_back(item.key(), item.value());
  std::vector<std::string> missing, mis_shaped, unexpected;
  std::set<std::string> known;
  for (const auto& [key, value] : params) {
    const std::string name = prefix + key;
    known.insert(name);
    if (!file.Contains(name)) {
      missing.push_back(key + " " + ShapeToString(value.sizes().vec()));
      continue;
    }
    const TensorView& view = file.Get(name);
    if (view.shape != value.sizes().vec()) {
      mis_shaped.push_back(key + ": file " + ShapeToString(view.shape) + ", model " +
                           ShapeToString(value.sizes().vec()));
    }
  }
  for (const auto& [name, view] : file.tensors()) {
    if (name.compare(0, prefix.size(), prefix) != 0 || known.count(name)) continue;
    const std::string local = name.substr(prefix.size());
    bool skip = false;
    for (const std::string& p : ignored) skip = skip || local.rfind(p, 0) == 0;
    if (skip) continue;  // not ported, allowed
    unexpected.push_back(local + " " + ShapeToString(view.shape));
  }
  if (!missing.empty() || !mis_shaped.empty() || !unexpected.empty()) {
    std::ostringstream os;
    os << what << " weights " << file.path() << " do not match the model configuration"
       << (prefix.empty() ? "" : " (tensor prefix '" + prefix + "')") << ":";
    AppendList(os, "missing", missing);
    AppendList(os, "wrong shape", mis_shaped);
    AppendList(os, "unexpected", unexpected);
    os << "\n  (is the --config right for this checkpoint?)";
    if (!help.empty()) os << "\n" << help;
    throw Error(os.str());
  }
  std::vector<std::string> non_finite;
  for (auto& [key, param] : params) {
    const TensorView& view = file.Get(prefix + key);
    torch::Tensor cpu = torch::empty(param.sizes(), torch::TensorOptions().dtype(torch::kFloat32));
    view.CopyToFloat(cpu.data_ptr<float>());
    // NaN or infinite weights make every output NaN: refuse them here, naming
    // the tensor, rather than producing NaN trajectories later.
    const std::int64_t bad = cpu.numel() - torch::isfinite(cpu).sum().item<std::int64_t>();
    if (bad > 0) non_finite.push_back(StrCat(prefix, key, " (", bad, " of ", cpu.numel(), " values)"));
    param.copy_(cpu.to(param.options()));
  }
  if (!non_finite.empty()) {
    std::ostringstream os;
    os << what << " weights " << file.path() << " hold NaN or infinite values (a damaged or wrongly converted file):";
    AppendList(os, "non-finite", non_finite);
    throw Error(os.str());
  }
}

void RandomizeWeights(torch::nn::Module& module, uint64_t seed) {
  torch::NoGradGuard no_grad;
  torch::manual_seed(seed);
  for (auto& item : module.named_parameters(true)) {
    const std::string& name = item.key();
    torch::Tensor& p = item.value();
    if (EndsWith(name, ".bias")) {
      p.zero_();
    } else if (EndsWith(name, ".gamma")) {
      p.fill_(0.01);
    } else if (p.dim() == 1 && EndsWith(name, ".weight")) {  // LayerNorm
      p.fill_(1.0);
    } else {
      p.normal_(0.0, 0.02);
    }
  }
}

}  // namespace magist3r::vggt
