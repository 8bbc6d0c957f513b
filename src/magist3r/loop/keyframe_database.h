// A keyframe database across agents: each entry is one submap's keyframe
// (agent, submap id, global descriptor, local features for verification).
// Queries return the best-scoring entries above `tau_loop`, skipping the
// querying agent's most recent submaps (temporal exclusion).
//
// What the score means ("normalised to [0, 1]"), by `normalisation`:
//  - "absolute":  the descriptor's own score in [0, 1] (for bow-orb the L1
//                 score 1 - |a - b|_1 / 2).
//  - "neighbour": raw / raw_ref clamped to [0, 1], where raw_ref is the score
//                 between the query and its temporal neighbour, the most
//                 recently added entry of the same agent (the previous
//                 submap): 1 means "as similar as the view a moment ago".
//                 This is what DBoW2 and ORB-SLAM do, because raw bag-of-words
//                 scores depend on the scene's texture and, for true loops,
//                 are far below 0.6 (see docs/benchmarks.md "Loop detection").
//                 A query without a usable neighbour (the agent's first
//                 submap, or raw_ref < min_reference_score) returns no
//                 candidates, as in DBoW2; its keyframe is still found later
//                 by the other agents' queries.
// The default is "neighbour" with tau_loop = 0.6.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "magist3r/loop/global_descriptor.h"
#include "magist3r/loop/orb_features.h"

namespace magist3r {

struct KeyframeDatabaseOptions {
  // Candidates returned per query at most (>= 1).
  int top_k = 5;
  // Normalised score a candidate needs, in [0, 1].
  double tau_loop = 0.6;
  // The querying agent's last `temporal_exclusion` added submaps are skipped
  // (>= 0); they overlap it by construction and are merged by the front end.
  int temporal_exclusion = 2;
  // "neighbour" or "absolute" (see above).
  std::string normalisation = "neighbour";
  // "neighbour": a reference score under this makes the query return nothing.
  double min_reference_score = 0.005;

  // Throws magist3r::Error naming the bad field.
  void Check() const;
};

struct KeyframeEntry {
  std::string agent;
  int submap_id = 0;
  DescriptorVector descriptor;
  // Shared: the database and verification only read it.
  std::shared_ptr<const KeyframeFeatures> features;
};

struct LoopCandidate {
  int entry = -1;  // index in the database
  std::string agent;
  int submap_id = 0;
  double raw_score = 0;  // the descriptor's score
  double score = 0;      // normalised (see the header comment)
};

struct KeyframeQuery {
  // Entries with score >= tau_loop, best first, at most top_k.
  std::vector<LoopCandidate> candidates;
  // The best top_k entries whatever their score (for diagnostics).
  std::vector<LoopCandidate> ranked;
  // "neighbour": the temporal neighbour's raw score (0 if there is none).
  double reference_score = 0;
  bool has_reference = false;
};

class KeyframeDatabase {
 public:
  KeyframeDatabase(std::shared_ptr<const GlobalDescriptor> descriptor, const KeyframeDatabaseOptions& options);

  // Adds an entry and returns its index. (agent, submap_id) must be new.
  int Add(KeyframeEntry entry);
  // Queries for `agent`'s new keyframe (not yet added). Entries of the same
  // agent among its last temporal_exclusion additions are skipped.
  KeyframeQuery Query(const std::string& agent, const DescriptorVector& descriptor) const;

  int size() const { return static_cast<int>(entries_.size()); }
  const KeyframeEntry& entry(int index) const { return entries_.at(index); }
  // The entry of (agent, submap_id), or nullptr.
  const KeyframeEntry* Find(const std::string& agent, int submap_id) const;
  const KeyframeDatabaseOptions& options() const { return options_; }
  const GlobalDescriptor& descriptor() const { return *descriptor_; }

 private:
  std::shared_ptr<const GlobalDescriptor> descriptor_;
  KeyframeDatabaseOptions options_;
  std::vector<KeyframeEntry> entries_;
};

}  // namespace magist3r
