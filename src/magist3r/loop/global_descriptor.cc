#include "magist3r/loop/global_descriptor.h"

#ifdef MAGIST3R_HAVE_SALAD
#include "magist3r/loop/salad_descriptor.h"
#endif

#include <cmath>
#include <cstdlib>
#include <filesystem>

#include "magist3r/io/file_utils.h"
#include "magist3r/util/check.h"

namespace magist3r {

DescriptorVector GlobalDescriptor::Compute(const Submap& submap, const OrbOptions& orb) const {
  return Compute(submap, ExtractKeyframeFeatures(submap, orb));
}

BowOrbDescriptor::BowOrbDescriptor(std::shared_ptr<const OrbVocabulary> vocabulary, const OrbOptions& orb)
    : vocabulary_(std::move(vocabulary)), orb_(orb) {
  MAGIST3R_CHECK(vocabulary_ != nullptr && !vocabulary_->empty(), "BowOrbDescriptor needs a vocabulary");
  orb_.Check();
}

DescriptorVector BowOrbDescriptor::FromOrb(const std::vector<OrbDescriptor>& descriptors) const {
  DescriptorVector v;
  v.dimension = vocabulary_->NumWords();
  for (const auto& [w, x] : vocabulary_->Transform(descriptors)) {
    v.indices.push_back(w);
    v.values.push_back(x);
  }
  return v;
}

DescriptorVector BowOrbDescriptor::Compute(const Submap&, const KeyframeFeatures& features) const {
  return FromOrb(features.orb.descriptors);
}

DescriptorVector BowOrbDescriptor::ComputeFromImage(const RgbImage& image) const {
  return FromOrb(ExtractOrb(image, orb_).descriptors);
}

double BowOrbDescriptor::Score(const DescriptorVector& a, const DescriptorVector& b) const {
  MAGIST3R_CHECK(a.dimension == b.dimension && a.indices.size() == a.values.size() &&
                     b.indices.size() == b.values.size(),
                 "BowOrbDescriptor::Score: descriptors of different vocabularies");
  double s = 0;
  std::size_t i = 0, j = 0;
  while (i < a.indices.size() && j < b.indices.size()) {
    if (a.indices[i] < b.indices[j]) {
      ++i;
    } else if (b.indices[j] < a.indices[i]) {
      ++j;
    } else {
      s += std::min(a.values[i], b.values[j]);
      ++i;
      ++j;
    }
  }
  return std::clamp(s, 0.0, 1.0);
}

std::vector<std::string> DefaultVocabularyCandidates() {
  std::vector<std::string> out;
  const std::filesystem::path exe_dir = ExecutableDirectory();
  // Installed: <prefix>/bin/magist3r and <prefix>/share/magist3r/orb_vocabulary.bin (the
  // relative path comes from the install layout, so an installed tree can be moved).
  if (!exe_dir.empty())
    out.push_back((exe_dir / MAGIST3R_DATA_FROM_BINDIR / "orb_vocabulary.bin").lexically_normal().string());
  out.push_back(MAGIST3R_DEFAULT_VOCABULARY);  // the source tree this binary was built from
  return out;
}

std::string DefaultVocabularyPath() {
  if (const char* env = std::getenv("MAGIST3R_VOCABULARY"); env != nullptr && *env != '\0') return env;
  const std::vector<std::string> candidates = DefaultVocabularyCandidates();
  for (const std::string& path : candidates) {
    std::error_code ec;
    if (std::filesystem::is_regular_file(path, ec)) return path;
  }
  return candidates.back();  // missing everywhere: the load error names the source-tree path
}

void GlobalDescriptorOptions::Check() const {
  MAGIST3R_REQUIRE(name == "bow-orb" || name == "salad", "--descriptor: unknown global descriptor '", name,
                   "' (known: bow-orb, salad)");
  orb.Check();
  if (name == "salad") {
#ifdef MAGIST3R_HAVE_SALAD
    MAGIST3R_REQUIRE(!salad.weights.empty(), "--descriptor salad needs --salad-weights FILE. ", SaladWeightsHelp());
#else
    ThrowError("--descriptor salad: this binary was built without LibTorch (MAGIST3R_WITH_TORCH=OFF)");
#endif
  }
}

std::unique_ptr<GlobalDescriptor> CreateGlobalDescriptor(const GlobalDescriptorOptions& options) {
  options.Check();
#ifdef MAGIST3R_HAVE_SALAD
  if (options.name == "salad") return std::make_unique<SaladDescriptor>(options.salad);
#endif
  const std::string path = options.vocabulary.empty() ? DefaultVocabularyPath() : options.vocabulary;
  auto voc = std::make_shared<const OrbVocabulary>(OrbVocabulary::Load(path));
  return std::make_unique<BowOrbDescriptor>(std::move(voc), options.orb);
}

}  // namespace magist3r
