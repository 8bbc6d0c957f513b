// Global descriptors of keyframes for place recognition, behind one
// interface, chosen by name (CreateGlobalDescriptor):
//   "bow-orb"  bag of binary words over ORB features (DBoW2-style, with the
//              vocabulary file shipped in data/, see orb_vocabulary.h); no
//              network weights.
//
//   "salad"    SALAD (DINOv2 + optimal-transport aggregation, Izquierdo and
//              Civera, CVPR 2024; the MAGiSt3R release's place recognition) on
//              the keyframe's RGB image (salad_descriptor.h, nn/salad): a
//              dense L2-normalised vector scored by max(0, cosine); needs the
//              converted weights, and a build with LibTorch.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "magist3r/frontend/submap.h"
#include "magist3r/io/image.h"
#include "magist3r/loop/orb_features.h"
#include "magist3r/loop/orb_vocabulary.h"
#include "magist3r/nn/salad/salad_runner.h"

namespace magist3r {

// A normalised descriptor: sparse (indices sorted, values at them) or dense
// (indices empty, values.size() == dimension). What "normalised" means is the
// descriptor's: L1 norm 1 for "bow-orb", L2 norm 1 for dense learned ones.
struct DescriptorVector {
  int dimension = 0;
  std::vector<std::uint32_t> indices;
  std::vector<float> values;

  bool sparse() const { return !indices.empty() || values.empty(); }
  bool empty() const { return values.empty(); }
};

class GlobalDescriptor {
 public:
  virtual ~GlobalDescriptor() = default;
  virtual std::string name() const = 0;
  // Length of the (dense) vector; for bags of words, the number of words.
  virtual int dimension() const = 0;
  // From a submap's keyframe. `features` are the keyframe's local features
  // (ExtractKeyframeFeatures) so that descriptors built on them do not extract
  // them twice; descriptors that ignore them (learned ones) read the submap.
  virtual DescriptorVector Compute(const Submap& submap, const KeyframeFeatures& features) const = 0;
  // From an image alone (retrieval benchmarks, vocabulary checks).
  virtual DescriptorVector ComputeFromImage(const RgbImage& image) const = 0;
  // Similarity in [0, 1], 1 = identical. Symmetric.
  virtual double Score(const DescriptorVector& a, const DescriptorVector& b) const = 0;

  // Extracts the keyframe features with `orb` and calls Compute.
  DescriptorVector Compute(const Submap& submap, const OrbOptions& orb = {}) const;
};

// Bag of binary words over ORB: L1-normalised tf-idf bag, L1 score.
class BowOrbDescriptor : public GlobalDescriptor {
 public:
  BowOrbDescriptor(std::shared_ptr<const OrbVocabulary> vocabulary, const OrbOptions& orb);
  std::string name() const override { return "bow-orb"; }
  int dimension() const override { return vocabulary_->NumWords(); }
  using GlobalDescriptor::Compute;
  DescriptorVector Compute(const Submap& submap, const KeyframeFeatures& features) const override;
  DescriptorVector ComputeFromImage(const RgbImage& image) const override;
  double Score(const DescriptorVector& a, const DescriptorVector& b) const override;

  DescriptorVector FromOrb(const std::vector<OrbDescriptor>& descriptors) const;
  const OrbVocabulary& vocabulary() const { return *vocabulary_; }

 private:
  std::shared_ptr<const OrbVocabulary> vocabulary_;
  OrbOptions orb_;
};

// The vocabulary shipped with the sources (data/orb_vocabulary.bin): the
// environment variable MAGIST3R_VOCABULARY if set, else the first candidate
// that exists, else the last candidate.
std::string DefaultVocabularyPath();
// Where the vocabulary is looked for, in order: beside an installed binary
// (<bin>/../share/magist3r/orb_vocabulary.bin, the install layout of
// `cmake --install`), then the source tree the binary was built from.
std::vector<std::string> DefaultVocabularyCandidates();

struct GlobalDescriptorOptions {
  // Descriptor name (--descriptor): "bow-orb" or "salad".
  std::string name = "bow-orb";
  // bow-orb: vocabulary file; empty = DefaultVocabularyPath().
  std::string vocabulary;
  // bow-orb: ORB extraction for ComputeFromImage.
  OrbOptions orb;
  // salad: the network (weights required; the torch-free runner options).
  SaladRunnerOptions salad;

  void Check() const;
};

// Throws magist3r::Error naming --descriptor for an unknown name, or the file
// for a vocabulary that does not load.
std::unique_ptr<GlobalDescriptor> CreateGlobalDescriptor(const GlobalDescriptorOptions& options);

}  // namespace magist3r
