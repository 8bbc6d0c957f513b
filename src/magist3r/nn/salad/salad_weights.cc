#include "magist3r/nn/salad/salad_weights.h"

#include <vector>

#include "magist3r/nn/salad/salad_runner.h"
#include "magist3r/util/check.h"

namespace magist3r::salad {

std::string DetectSaladPrefix(const SafetensorsFile& file) {
  if (file.Contains("backbone.model.cls_token")) return "";
  if (file.Contains("w.backbone.model.cls_token")) return "w.";
  ThrowError(file.path(),
             " does not look like SALAD weights: no tensor 'backbone.model.cls_token' (nor "
             "'w.backbone.model.cls_token'). ",
             SaladWeightsHelp());
}

SaladAggregatorSizes ReadAggregatorSizes(const SafetensorsFile& file, const std::string& prefix) {
  auto shape = [&](const std::string& name, std::size_t rank) {
    const std::string full = prefix + name;
    MAGIST3R_REQUIRE(file.Contains(full), file.path(), ": SALAD weights lack tensor '", full,
                     "' (the aggregator's sizes are read from it). ", SaladWeightsHelp());
    const std::vector<std::int64_t>& s = file.Get(full).shape;
    MAGIST3R_REQUIRE(s.size() == rank, file.path(), ": tensor '", full, "' must have ", rank, " dimensions, got ",
                     ShapeToString(s));
    for (std::int64_t d : s)
      MAGIST3R_REQUIRE(d > 0 && d <= 65536, file.path(), ": tensor '", full, "' has shape ", ShapeToString(s),
                       "; every size must be in [1, 65536]");
    return s;
  };
  SaladAggregatorSizes z;
  const auto token0 = shape("aggregator.token_features.0.weight", 2);
  z.hidden = static_cast<int>(token0[0]);
  z.num_channels = static_cast<int>(token0[1]);
  z.token_dim = static_cast<int>(shape("aggregator.token_features.2.weight", 2)[0]);
  z.num_clusters = static_cast<int>(shape("aggregator.score.3.weight", 4)[0]);
  z.cluster_dim = static_cast<int>(shape("aggregator.cluster_features.3.weight", 4)[0]);
  return z;
}

}  // namespace magist3r::salad
