// A hierarchical vocabulary of binary words over ORB descriptors, as in
// DBoW2 (Galvez-Lopez and Tardos, "Bags of Binary Words for Fast Place
// Recognition in Image Sequences", T-RO 2012):
//  - a tree with `branching` (k) children per node and `levels` (L) levels,
//    built top-down by k-majority clustering (k-means++ seeding under the
//    Hamming distance, centres updated by bitwise majority vote); a node
//    with at most k descriptors gets one leaf per descriptor;
//  - the leaves are the words; a word's weight is its inverse document
//    frequency idf = log(N / n_i) over the N training images (n_i images
//    contain the word);
//  - an image's bag of words is tf-idf (tf = the word's share of the image's
//    features), L1-normalised;
//  - two bags score s = 1 - |a - b|_1 / 2 = sum_i min(a_i, b_i), in [0, 1].
//
// File format (little endian), see Save():
//   "M3RORBVC" (8 bytes), uint32 version (1), uint32 branching, uint32 levels,
//   uint32 num_nodes, uint32 num_words, uint64 num_training_images, then per
//   node: uint32 parent (root: 0xFFFFFFFF), int32 word (-1 for inner nodes),
//   float weight, 32 bytes descriptor; then uint64 FNV-1a hash of every byte
//   before it.
#pragma once

#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "magist3r/loop/orb_features.h"

namespace magist3r {

struct VocabularyOptions {
  // Children per node (k, >= 2).
  int branching = 10;
  // Depth of the tree (L, >= 1): at most k^L words.
  int levels = 4;
  // k-majority iterations per node (>= 1).
  int max_iterations = 10;
  // Seed of the k-means++ seeding.
  std::uint64_t seed = 0;

  // Throws magist3r::Error naming the bad field.
  void Check() const;
};

// Sparse L1-normalised tf-idf vector: (word, weight), sorted by word.
using BowVector = std::vector<std::pair<std::uint32_t, float>>;

class OrbVocabulary {
 public:
  OrbVocabulary() = default;

  // `images[i]` holds the descriptors of training image i. Throws
  // magist3r::Error if there are no descriptors at all.
  static OrbVocabulary Train(const std::vector<std::vector<OrbDescriptor>>& images,
                             const VocabularyOptions& options);
  // Throws magist3r::Error naming `path` when it is missing or corrupt.
  static OrbVocabulary Load(const std::string& path);
  void Save(const std::string& path) const;

  bool empty() const { return words_.empty(); }
  int NumWords() const { return static_cast<int>(words_.size()); }
  int NumNodes() const { return static_cast<int>(nodes_.size()); }
  int branching() const { return branching_; }
  int levels() const { return levels_; }
  std::uint64_t num_training_images() const { return num_training_images_; }

  // The leaf a descriptor falls into (descending by nearest child).
  int WordOf(const OrbDescriptor& d) const;
  double WordWeight(int word) const { return nodes_[words_[word]].weight; }
  // L1-normalised tf-idf bag; empty when `descriptors` is empty.
  BowVector Transform(const std::vector<OrbDescriptor>& descriptors) const;
  // 1 - |a - b|_1 / 2 for L1-normalised bags, in [0, 1].
  static double Score(const BowVector& a, const BowVector& b);

  bool operator==(const OrbVocabulary& other) const;

 private:
  struct Node {
    std::uint32_t parent = 0xFFFFFFFFu;
    std::int32_t word = -1;
    float weight = 0;
    OrbDescriptor descriptor{};
    std::vector<std::uint32_t> children;
    bool operator==(const Node& o) const {
      return parent == o.parent && word == o.word && weight == o.weight && descriptor == o.descriptor;
    }
  };
  void BuildFromNodes();  // children and word list from parents and words

  int branching_ = 0;
  int levels_ = 0;
  std::uint64_t num_training_images_ = 0;
  std::vector<Node> nodes_;               // node 0 is the root
  std::vector<std::uint32_t> words_;      // word id -> node
};

}  // namespace magist3r
