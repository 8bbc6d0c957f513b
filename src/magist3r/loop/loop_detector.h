// Loop detection for a stream of submaps from several agents: global
// descriptor -> keyframe database query -> geometric verification of each
// candidate -> the submap joins the database. One object, owned by one thread
// (the map server's detection stage); it keeps no scratch state between calls
// beyond the database.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "magist3r/frontend/submap.h"
#include "magist3r/loop/global_descriptor.h"
#include "magist3r/loop/keyframe_database.h"
#include "magist3r/loop/loop_verification.h"
#include "magist3r/loop/orb_features.h"

namespace magist3r {

struct LoopDetectorOptions {
  GlobalDescriptorOptions descriptor;
  OrbOptions orb;
  KeyframeDatabaseOptions database;
  LoopVerificationOptions verification;

  void Check() const;
};

struct DetectedLoop {
  std::string query_agent;
  int query_submap = 0;
  std::string candidate_agent;
  int candidate_submap = 0;
  double raw_score = 0;
  double score = 0;  // normalised, >= tau_loop
  LoopVerification verification;
};

class LoopDetector {
 public:
  // Creates the descriptor from options.descriptor (loads the vocabulary).
  explicit LoopDetector(const LoopDetectorOptions& options);
  // With a descriptor made elsewhere (shared between detectors, or for tests).
  LoopDetector(const LoopDetectorOptions& options, std::shared_ptr<const GlobalDescriptor> descriptor);

  // Queries with the submap's keyframe, verifies every candidate over
  // tau_loop, then adds the keyframe. Returns every candidate with its
  // verification (callers keep those with verification.verified).
  std::vector<DetectedLoop> Process(const Submap& submap);
  // The same from precomputed data (what an agent sends the map server).
  std::vector<DetectedLoop> Process(const std::string& agent, int submap_id, DescriptorVector descriptor,
                                    std::shared_ptr<const KeyframeFeatures> features);

  const KeyframeDatabase& database() const { return database_; }
  const GlobalDescriptor& descriptor() const { return *descriptor_; }
  std::shared_ptr<const GlobalDescriptor> shared_descriptor() const { return descriptor_; }

 private:
  LoopDetectorOptions options_;
  std::shared_ptr<const GlobalDescriptor> descriptor_;
  KeyframeDatabase database_;
};

}  // namespace magist3r
