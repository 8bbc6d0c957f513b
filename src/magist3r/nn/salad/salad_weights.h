// Reading SALAD weights (torch-free): the tensor prefix and the aggregator's
// sizes from the shapes in a safetensors file.
#pragma once

#include <string>

#include "magist3r/io/safetensors.h"
#include "magist3r/nn/salad/salad_config.h"

namespace magist3r::salad {

// "" when the file holds "backbone.model.cls_token", "w." for a parity-vector
// file; throws naming the file and SaladWeightsHelp() otherwise.
std::string DetectSaladPrefix(const SafetensorsFile& file);

// The sizes the reference wrapper reads: num_channels from
// token_features.0.weight, num_clusters from score.3.weight, cluster_dim from
// cluster_features.3.weight, token_dim from token_features.2.weight. Throws
// naming the tensor that is missing or of the wrong rank.
SaladAggregatorSizes ReadAggregatorSizes(const SafetensorsFile& file, const std::string& prefix);

}  // namespace magist3r::salad
