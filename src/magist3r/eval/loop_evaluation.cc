#include "magist3r/eval/loop_evaluation.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <set>

#include "magist3r/util/check.h"

namespace magist3r {

void LoopEvaluationOptions::Check() const {
  MAGIST3R_REQUIRE(min_overlap > 0 && min_overlap <= 1, "--loop-overlap must be in (0, 1], got ",
                   min_overlap);
  MAGIST3R_REQUIRE(max_depth > 0, "LoopEvaluationOptions.max_depth must be > 0, got ", max_depth);
  MAGIST3R_REQUIRE(sample_stride >= 1, "LoopEvaluationOptions.sample_stride must be >= 1, got ", sample_stride);
  MAGIST3R_REQUIRE(depth_tolerance > 0 && depth_tolerance < 1,
                   "LoopEvaluationOptions.depth_tolerance must be in (0, 1), got ", depth_tolerance);
  MAGIST3R_REQUIRE(temporal_exclusion >= 0, "LoopEvaluationOptions.temporal_exclusion must be >= 0, got ",
                   temporal_exclusion);
}

namespace {

bool HasDepth(const LoopGroundTruthKeyframe& k) {
  return !k.depth.empty() && k.depth.width == k.camera.width && k.depth.height == k.camera.height;
}

double DirectionalOverlap(const LoopGroundTruthKeyframe& a, const LoopGroundTruthKeyframe& b,
                          const LoopEvaluationOptions& o) {
  const Rigid3d b_from_a = b.world_from_cam.Inverse() * a.world_from_cam;
  const bool a_depth = HasDepth(a), b_depth = HasDepth(b);
  int samples = 0, seen = 0;
  auto test = [&](const Eigen::Vector3d& p_a) {
    ++samples;
    const Eigen::Vector3d p = b_from_a * p_a;
    if (!(p.z() > 0)) return;
    const Eigen::Vector2d uv = b.camera.Project(p);
    if (!b.camera.InImage(uv)) return;
    if (b_depth) {
      const int x = std::clamp(static_cast<int>(std::lround(uv.x())), 0, b.camera.width - 1);
      const int y = std::clamp(static_cast<int>(std::lround(uv.y())), 0, b.camera.height - 1);
      const float zb = b.depth.at(x, y);
      if (!(zb > 0) || std::abs(p.z() / zb - 1.0) > o.depth_tolerance) return;
    } else if (p.z() > o.max_depth) {
      return;
    }
    ++seen;
  };
  for (int v = o.sample_stride / 2; v < a.camera.height; v += o.sample_stride)
    for (int u = o.sample_stride / 2; u < a.camera.width; u += o.sample_stride) {
      if (a_depth) {
        const float z = a.depth.at(u, v);
        if (z > 0 && std::isfinite(z)) test(a.camera.Unproject(Eigen::Vector2d(u, v), z));
      } else {
        for (int k = 1; k <= 8; ++k) test(a.camera.Unproject(Eigen::Vector2d(u, v), o.max_depth * k / 8.0));
      }
    }
  return samples > 0 ? static_cast<double>(seen) / samples : 0.0;
}

}  // namespace

double ViewOverlap(const LoopGroundTruthKeyframe& a, const LoopGroundTruthKeyframe& b,
                   const LoopEvaluationOptions& options) {
  options.Check();
  return std::min(DirectionalOverlap(a, b, options), DirectionalOverlap(b, a, options));
}

std::string LoopEvaluation::Summary() const {
  return StrCat("pairs ", num_pairs, ", true loops ", true_loops, ", detected ", detected, " (TP ", true_positives,
                ", FP ", false_positives, "), precision ", precision, ", recall ", recall);
}

namespace {

// The largest overlap over every pair of views of a and b.
double WindowOverlap(const LoopGroundTruthKeyframe& a, const LoopGroundTruthKeyframe& b,
                     const LoopEvaluationOptions& options) {
  double best = ViewOverlap(a, b, options);
  const std::size_t na = a.other_views.size() + 1, nb = b.other_views.size() + 1;
  for (std::size_t i = 0; i < na; ++i)
    for (std::size_t j = 0; j < nb; ++j) {
      if (i == 0 && j == 0) continue;
      best = std::max(best, ViewOverlap(i == 0 ? a : a.other_views[i - 1], j == 0 ? b : b.other_views[j - 1], options));
    }
  return best;
}

}  // namespace

LoopEvaluation EvaluateLoops(const std::vector<LoopGroundTruthKeyframe>& keyframes,
                             const std::vector<LoopPair>& detected, const LoopEvaluationOptions& options) {
  options.Check();
  std::map<std::pair<std::string, int>, int> index;
  for (std::size_t i = 0; i < keyframes.size(); ++i)
    index[{keyframes[i].agent, keyframes[i].submap_id}] = static_cast<int>(i);
  auto excluded = [&](int i, int j) {
    return keyframes[i].agent == keyframes[j].agent &&
           (options.inter_agent_only ||
            std::abs(keyframes[i].submap_id - keyframes[j].submap_id) <= options.temporal_exclusion);
  };
  const int n = static_cast<int>(keyframes.size());
  std::vector<std::vector<double>> overlap(n, std::vector<double>(n, 0.0));
  LoopEvaluation e;
  for (int i = 0; i < n; ++i)
    for (int j = i + 1; j < n; ++j) {
      if (excluded(i, j)) continue;
      ++e.num_pairs;
      overlap[i][j] = overlap[j][i] = WindowOverlap(keyframes[i], keyframes[j], options);
      e.true_loops += overlap[i][j] >= options.min_overlap;
    }
  std::set<std::pair<int, int>> seen;
  for (const LoopPair& p : detected) {
    const auto a = index.find({p.agent_a, p.submap_a});
    const auto b = index.find({p.agent_b, p.submap_b});
    MAGIST3R_REQUIRE(a != index.end() && b != index.end(), "EvaluateLoops: detected loop ", p.agent_a, "/",
                     p.submap_a, " - ", p.agent_b, "/", p.submap_b, " names a keyframe without ground truth");
    const int i = std::min(a->second, b->second), j = std::max(a->second, b->second);
    if (i == j || excluded(i, j) || !seen.insert({i, j}).second) continue;
    ++e.detected;
    if (overlap[i][j] >= options.min_overlap) {
      ++e.true_positives;
    } else {
      ++e.false_positives;
      e.false_positive_pairs.push_back(p);
      e.false_positive_overlaps.push_back(overlap[i][j]);
    }
  }
  for (int i = 0; i < n; ++i)
    for (int j = i + 1; j < n; ++j)
      if (!excluded(i, j) && overlap[i][j] >= options.min_overlap && !seen.count({i, j})) {
        e.missed_pairs.push_back({keyframes[i].agent, keyframes[i].submap_id, keyframes[j].agent,
                                  keyframes[j].submap_id});
        e.missed_overlaps.push_back(overlap[i][j]);
      }
  e.precision = e.detected > 0 ? static_cast<double>(e.true_positives) / e.detected : 1.0;
  e.recall = e.true_loops > 0 ? static_cast<double>(e.true_positives) / e.true_loops : 1.0;
  // Per pair of agents.
  std::map<std::pair<std::string, std::string>, AgentPairLoops> pairs;
  auto pair_of = [&](int i, int j) -> AgentPairLoops& {
    std::string a = keyframes[i].agent, b = keyframes[j].agent;
    if (b < a) std::swap(a, b);
    AgentPairLoops& p = pairs[{a, b}];
    p.agent_a = a;
    p.agent_b = b;
    return p;
  };
  for (int i = 0; i < n; ++i)
    for (int j = i + 1; j < n; ++j)
      if (!excluded(i, j) && keyframes[i].agent != keyframes[j].agent) {
        const bool true_loop = overlap[i][j] >= options.min_overlap;
        const bool found = seen.count({i, j}) > 0;
        if (!true_loop && !found) continue;
        AgentPairLoops& p = pair_of(i, j);
        p.true_loops += true_loop;
        p.detected += found;
        p.true_positives += true_loop && found;
      }
  for (auto& [key, p] : pairs) {
    p.recall = p.true_loops > 0 ? static_cast<double>(p.true_positives) / p.true_loops : 1.0;
    p.precision = p.detected > 0 ? static_cast<double>(p.true_positives) / p.detected : 1.0;
    e.by_agent_pair.push_back(p);
  }
  return e;
}

}  // namespace magist3r
