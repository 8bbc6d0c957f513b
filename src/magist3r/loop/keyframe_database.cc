#include "magist3r/loop/keyframe_database.h"

#include <algorithm>
#include <unordered_map>

#include "magist3r/util/check.h"

namespace magist3r {

void KeyframeDatabaseOptions::Check() const {
  MAGIST3R_REQUIRE(top_k >= 1, "KeyframeDatabaseOptions.top_k must be >= 1, got ", top_k);
  MAGIST3R_REQUIRE(tau_loop >= 0 && tau_loop <= 1, "--tau-loop must be in [0, 1], got ",
                   tau_loop);
  MAGIST3R_REQUIRE(temporal_exclusion >= 0, "KeyframeDatabaseOptions.temporal_exclusion must be >= 0, got ",
                   temporal_exclusion);
  MAGIST3R_REQUIRE(normalisation == "neighbour" || normalisation == "absolute",
                   "KeyframeDatabaseOptions.normalisation must be 'neighbour' or 'absolute', got '",
                   normalisation, "'");
  MAGIST3R_REQUIRE(min_reference_score > 0 && min_reference_score < 1,
                   "KeyframeDatabaseOptions.min_reference_score must be in (0, 1), got ", min_reference_score);
}

KeyframeDatabase::KeyframeDatabase(std::shared_ptr<const GlobalDescriptor> descriptor,
                                   const KeyframeDatabaseOptions& options)
    : descriptor_(std::move(descriptor)), options_(options) {
  MAGIST3R_CHECK(descriptor_ != nullptr, "KeyframeDatabase needs a descriptor");
  options_.Check();
}

int KeyframeDatabase::Add(KeyframeEntry entry) {
  for (const auto& e : entries_)
    MAGIST3R_CHECK(!(e.agent == entry.agent && e.submap_id == entry.submap_id),
                   "submap added twice to the keyframe database");
  entries_.push_back(std::move(entry));
  return static_cast<int>(entries_.size()) - 1;
}

const KeyframeEntry* KeyframeDatabase::Find(const std::string& agent, int submap_id) const {
  for (auto it = entries_.rbegin(); it != entries_.rend(); ++it)
    if (it->submap_id == submap_id && it->agent == agent) return &*it;
  return nullptr;
}

KeyframeQuery KeyframeDatabase::Query(const std::string& agent, const DescriptorVector& descriptor) const {
  KeyframeQuery q;
  // The querying agent's last `temporal_exclusion` entries, newest first.
  std::vector<int> own_recent;
  for (int i = size() - 1; i >= 0 && static_cast<int>(own_recent.size()) < std::max(1, options_.temporal_exclusion);
       --i)
    if (entries_[i].agent == agent) own_recent.push_back(i);
  const bool neighbour = options_.normalisation == "neighbour";
  if (neighbour && !own_recent.empty()) {
    q.reference_score = descriptor_->Score(descriptor, entries_[own_recent.front()].descriptor);
    q.has_reference = q.reference_score >= options_.min_reference_score;
  }
  const int excluded = std::min<int>(options_.temporal_exclusion, own_recent.size());
  for (int i = 0; i < size(); ++i) {
    if (std::find(own_recent.begin(), own_recent.begin() + excluded, i) != own_recent.begin() + excluded) continue;
    LoopCandidate c;
    c.entry = i;
    c.agent = entries_[i].agent;
    c.submap_id = entries_[i].submap_id;
    c.raw_score = descriptor_->Score(descriptor, entries_[i].descriptor);
    if (neighbour)
      c.score = q.has_reference ? std::min(1.0, c.raw_score / q.reference_score) : 0.0;
    else
      c.score = c.raw_score;
    q.ranked.push_back(std::move(c));
  }
  std::sort(q.ranked.begin(), q.ranked.end(), [](const LoopCandidate& a, const LoopCandidate& b) {
    return a.raw_score != b.raw_score ? a.raw_score > b.raw_score : a.entry < b.entry;
  });
  if (static_cast<int>(q.ranked.size()) > options_.top_k) q.ranked.resize(options_.top_k);
  if (!neighbour || q.has_reference)
    for (const auto& c : q.ranked)
      if (c.score >= options_.tau_loop) q.candidates.push_back(c);
  return q;
}

}  // namespace magist3r
