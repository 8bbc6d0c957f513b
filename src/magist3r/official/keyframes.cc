#include "magist3r/official/keyframes.h"

#include <algorithm>
#include <limits>
#include <numeric>
#include <tuple>

#include "magist3r/util/check.h"

namespace magist3r::official {

std::vector<std::vector<int>> MakeWindows(int num_frames, int win_len, int stride) {
  MAGIST3R_REQUIRE(num_frames >= 1 && win_len >= 1 && stride >= 1, "windows: need frames, length and stride >= 1, "
                   "got ", num_frames, ", ", win_len, ", ", stride);
  const int span = win_len - 1;
  auto range = [](int start, int len) {
    std::vector<int> w(len);
    std::iota(w.begin(), w.end(), start);
    return w;
  };
  if (num_frames - 1 < span) return {range(0, num_frames)};
  std::vector<std::vector<int>> windows;
  int start = 0;
  while (start + span <= num_frames - 1) {
    windows.push_back(range(start, win_len));
    start += stride;
  }
  if (windows.back().back() < num_frames - 1) windows.push_back(range(num_frames - 1 - span, win_len));
  return windows;
}

void KeyframeDatabase::AddOrUpdate(int frame, KeyframeEntry entry) {
  auto it = entries_.find(frame);
  if (it == entries_.end()) {
    entries_.emplace(frame, std::move(entry));
    return;
  }
  if (entry.score <= it->second.score) return;
  entry.tokens = it->second.tokens;
  it->second = std::move(entry);
}

Retrieval Retrieve(const std::map<int, KeyframeEntry>& pool, const std::vector<std::vector<float>>& query, int k) {
  MAGIST3R_REQUIRE(!pool.empty(), "reference retrieval: the keyframe pool is empty");
  MAGIST3R_REQUIRE(!query.empty(), "reference retrieval: no query descriptors");
  struct Candidate {
    bool low;
    double sim;
    int order;
    int frame;
  };
  std::vector<Candidate> c;
  Retrieval r;
  r.top_similarity = -std::numeric_limits<double>::infinity();
  int order = 0;
  for (const auto& [frame, e] : pool) {  // ascending frame ids, as sorted(pool)
    double sim = -std::numeric_limits<double>::infinity();
    for (const auto& q : query) {
      MAGIST3R_REQUIRE(q.size() == e.descriptor.size(), "reference retrieval: descriptor of frame ", frame, " has ",
                       e.descriptor.size(), " values, the query ", q.size());
      double dot = 0;
      for (std::size_t i = 0; i < q.size(); ++i) dot += static_cast<double>(q[i]) * e.descriptor[i];
      sim = std::max(sim, static_cast<double>(static_cast<float>(dot)));
    }
    r.top_similarity = std::max(r.top_similarity, sim);
    c.push_back({e.low_conf, sim, order++, frame});
  }
  std::sort(c.begin(), c.end(), [](const Candidate& a, const Candidate& b) {
    return std::make_tuple(a.low, -a.sim, a.order) < std::make_tuple(b.low, -b.sim, b.order);
  });
  for (std::size_t i = 0; i < c.size() && static_cast<int>(i) < k; ++i) r.frames.push_back(c[i].frame);
  return r;
}

Retrieval SelectReferences(const KeyframeDatabase& db, const std::map<int, KeyframeEntry>& previous_window, int window,
                           const std::vector<std::vector<float>>& query, const ReferenceOptions& o,
                           std::map<int, KeyframeEntry>* pool) {
  std::map<int, KeyframeEntry> p = db.entries();
  if (window <= o.bootstrap_windows) p.insert(previous_window.begin(), previous_window.end());  // setdefault
  Retrieval r = Retrieve(p, query, o.num_refs);
  if (r.top_similarity < o.salad_thres) {
    p = db.entries();
    p.insert(previous_window.begin(), previous_window.end());
    r = Retrieve(p, query, o.num_refs);
  }
  if (pool) *pool = std::move(p);
  return r;
}

}  // namespace magist3r::official
