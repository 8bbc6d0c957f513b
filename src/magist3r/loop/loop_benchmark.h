// Loop detection on a dataset with ground truth, for benchmarks: every agent
// is cut into windows and predicted by a point-map source (simulated by
// default), the submaps reach one LoopDetector interleaved by window index
// (as they would arrive from agents running at the same time), and the
// verified loops are scored against ground-truth view overlap
// (loop_evaluation.h). Also reports retrieval alone (candidates over
// tau_loop, before verification) and the raw descriptor scores, which is what
// docs/benchmarks.md "Loop detection" records.
#pragma once

#include <string>
#include <vector>

#include "magist3r/frontend/source_factory.h"
#include "magist3r/frontend/window.h"
#include "magist3r/io/dataset.h"
#include "magist3r/loop/loop_detector.h"
#include "magist3r/eval/loop_evaluation.h"

namespace magist3r {

struct LoopBenchmarkOptions {
  WindowOptions windows;
  PointMapSourceOptions source;
  SubmapOptions submap;
  LoopDetectorOptions detector;
  LoopEvaluationOptions evaluation;
  // Agents to use (empty = all).
  std::vector<std::string> agents;

  void Check() const;
};

struct LoopBenchmarkResult {
  int num_submaps = 0;
  LoopEvaluation retrieval;  // every candidate over tau_loop counts as detected
  LoopEvaluation verified;   // only verified ones
  // Raw descriptor scores: of the best true-loop candidate of each query, of
  // the best non-loop candidate, and of the temporal neighbour.
  std::vector<double> raw_true, raw_false, raw_neighbour;
  // Error of each verified loop's Sim(3) against ground truth (submap scale
  // from its keyframe depth against the GT depth): rotation in degrees,
  // translation relative to the query keyframe's median depth, |log scale ratio|.
  std::vector<double> rotation_error_deg, translation_error_rel, scale_error_log;
  // Retrieved candidates that verification rejected: pair, GT overlap, reason.
  std::vector<std::string> rejections;
  double seconds_per_query = 0;         // descriptor + query + verification
  double seconds_per_verification = 0;  // mean over the candidates verified
  std::string Report() const;
};

LoopBenchmarkResult RunLoopBenchmark(const Dataset& dataset, const LoopBenchmarkOptions& options);

}  // namespace magist3r
