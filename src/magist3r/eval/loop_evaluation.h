// Precision and recall of detected loops against ground truth view overlap.
//
// A pair of keyframes is a true loop when their views overlap by at least
// `min_overlap`: the overlap of A with B is the fraction of A's samples that B
// sees, where A's samples are its ground-truth depth back-projected (every
// sample_stride-th pixel) and "B sees" means in B's image, in front of B and,
// when B has depth, at the depth B sees there (not occluded); without depth
// the samples fill A's view frustum up to max_depth and "B sees" means inside
// B's frustum. The pair's overlap is the smaller of the two directions.
// Same-agent pairs within temporal_exclusion submaps of each other are left out
// (neither true loops nor false detections): the database never returns them.
// With inter_agent_only, every same-agent pair is left out the same way.
#pragma once

#include <string>
#include <vector>

#include "magist3r/geometry/camera.h"
#include "magist3r/geometry/rigid3d.h"
#include "magist3r/io/image.h"

namespace magist3r {

struct LoopGroundTruthKeyframe {
  std::string agent;
  int submap_id = 0;
  PinholeCamera camera;
  Rigid3d world_from_cam;  // ground truth, metres
  DepthImage depth;        // ground-truth z-depth (metres) at `camera`'s size; may be empty
  // Other frames of the submap's window (its first and last, with no other
  // views of their own). When any keyframe has them, a pair's overlap is the
  // largest over every pair of their views: the pair is a true loop when
  // any frames of the two windows see the same place (what verification
  // over several views per submap can find).
  std::vector<LoopGroundTruthKeyframe> other_views;
};

struct LoopEvaluationOptions {
  // Overlap that makes a pair a true loop, in (0, 1].
  double min_overlap = 0.3;
  // Frustum far plane (metres) for keyframes without depth.
  double max_depth = 4.0;
  // Pixel stride of the samples (>= 1).
  int sample_stride = 4;
  // Relative depth agreement for "B sees this point".
  double depth_tolerance = 0.05;
  // Same-agent pairs with |submap id difference| <= this are left out.
  int temporal_exclusion = 2;
  // Leave out every pair of keyframes of the same agent (pairs, true loops and
  // detections alike): the inter-agent loops alone.
  bool inter_agent_only = false;

  void Check() const;
};

// The smaller of the two directional overlaps, in [0, 1] (of a and b
// themselves; their other_views are not looked at).
double ViewOverlap(const LoopGroundTruthKeyframe& a, const LoopGroundTruthKeyframe& b,
                   const LoopEvaluationOptions& options);

struct LoopPair {
  std::string agent_a;
  int submap_a = 0;
  std::string agent_b;
  int submap_b = 0;
};

// The loops between two agents (agent_a < agent_b by name), counted as in
// LoopEvaluation.
struct AgentPairLoops {
  std::string agent_a, agent_b;
  int true_loops = 0;
  int detected = 0;
  int true_positives = 0;
  double recall = 1;     // true_positives / true_loops (1 when there are none)
  double precision = 1;  // true_positives / detected (1 when nothing is detected)
};

struct LoopEvaluation {
  int num_pairs = 0;        // pairs considered (after temporal and inter-agent exclusion)
  int true_loops = 0;       // of them, with overlap >= min_overlap
  int detected = 0;         // distinct detected pairs among the considered ones
  int true_positives = 0;
  int false_positives = 0;
  double precision = 1;     // true_positives / detected (1 when nothing is detected)
  double recall = 1;        // true_positives / true_loops (1 when there are none)
  std::vector<LoopPair> false_positive_pairs;
  std::vector<double> false_positive_overlaps;
  // True loops that were not detected, with their overlaps (where recall is
  // lost: join them with run.json's server.loops to see why).
  std::vector<LoopPair> missed_pairs;
  std::vector<double> missed_overlaps;
  // Every pair of agents with a true loop or a detection between them, by
  // agent names.
  std::vector<AgentPairLoops> by_agent_pair;
  std::string Summary() const;
};

// `detected`: verified loops, either order, duplicates ignored. Throws
// magist3r::Error if a detected pair names a keyframe that is not listed.
LoopEvaluation EvaluateLoops(const std::vector<LoopGroundTruthKeyframe>& keyframes,
                             const std::vector<LoopPair>& detected, const LoopEvaluationOptions& options);

}  // namespace magist3r
