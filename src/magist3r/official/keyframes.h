// The official MAGiSt3R pipeline's windows, keyframe database and reference
// retrieval (ZoranGong/magist3r d28279d8: magist3r/keyframes.py, recon.py's
// retrieve and the pool logic of its main loop), torch-free.
#pragma once

#include <cstdint>
#include <map>
#include <memory>
#include <vector>

namespace magist3r::official {

// keyframes.make_windows: windows of win_len consecutive indices every stride,
// the last one moved back to end at the last index; one window of everything
// when there are fewer than win_len.
std::vector<std::vector<int>> MakeWindows(int num_frames, int win_len, int stride);

// What the database keeps per keyframe. The tokens are what MAGMA reads when
// the frame is a reference (the authors keep them in half precision); they
// stay those of the first entry of the frame (add_or_update keeps them).
struct KeyframeEntry {
  int window = -1;       // the window that placed it (-1: none)
  bool low_conf = false;
  double score = 0;      // its placement's confidence
  std::vector<float> descriptor;       // SALAD, unit norm
  std::shared_ptr<const void> tokens;  // the frame's MAGMA tokens (opaque here)
  std::shared_ptr<const void> points;  // its global points, validity and pose (opaque here)
};

// keyframes.KeyframeDatabase.
class KeyframeDatabase {
 public:
  // A new frame is added; a known one is replaced only by a higher score, and
  // then keeps its first tokens.
  void AddOrUpdate(int frame, KeyframeEntry entry);
  const std::map<int, KeyframeEntry>& entries() const { return entries_; }
  std::size_t size() const { return entries_.size(); }

 private:
  std::map<int, KeyframeEntry> entries_;
};

struct Retrieval {
  std::vector<int> frames;  // best first; frames[0] is the primary reference
  double top_similarity = 0;
};

// recon.retrieve: each pool frame's similarity is the maximum over the query
// window's descriptors; frames that are not low-confidence come first, then by
// similarity, then by frame id; the top k. top_similarity is over all frames.
Retrieval Retrieve(const std::map<int, KeyframeEntry>& pool, const std::vector<std::vector<float>>& query, int k);

// recon.py's CFG for the references.
struct ReferenceOptions {
  int num_refs = 6;
  int bootstrap_windows = 2;  // windows 1..2 also see the previous window's frames
  double salad_thres = 0.70;  // below it, retrieval falls back to database + previous window
};

// The references of window `window` (>= 1): the database (plus the previous
// window's frames while bootstrapping), then, if the best similarity is under
// salad_thres, the database plus the previous window's frames. `pool` gets the
// pool the references come from.
Retrieval SelectReferences(const KeyframeDatabase& db, const std::map<int, KeyframeEntry>& previous_window, int window,
                           const std::vector<std::vector<float>>& query, const ReferenceOptions& options,
                           std::map<int, KeyframeEntry>* pool);

}  // namespace magist3r::official
