#include "magist3r/loop/loop_verification.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "magist3r/alignment/depth_consistency.h"
#include "magist3r/alignment/submap_aligner.h"
#include "magist3r/geometry/ransac.h"
#include "magist3r/geometry/umeyama.h"
#include "magist3r/util/check.h"

namespace magist3r {

void LoopVerificationOptions::Check() const {
  MAGIST3R_REQUIRE(match_ratio > 0 && match_ratio <= 1,
                   "LoopVerificationOptions.match_ratio must be in (0, 1], got ", match_ratio);
  MAGIST3R_REQUIRE(max_hamming_distance >= 0 && max_hamming_distance <= 256,
                   "LoopVerificationOptions.max_hamming_distance must be in [0, 256], got ", max_hamming_distance);
  MAGIST3R_REQUIRE(inlier_threshold_relative > 0 && inlier_threshold_relative < 1,
                   "LoopVerificationOptions.inlier_threshold_relative must be in (0, 1), got ",
                   inlier_threshold_relative);
  MAGIST3R_REQUIRE(ransac_max_iterations >= 1, "LoopVerificationOptions.ransac_max_iterations must be >= 1, got ",
                   ransac_max_iterations);
  MAGIST3R_REQUIRE(ransac_confidence > 0 && ransac_confidence < 1,
                   "LoopVerificationOptions.ransac_confidence must be in (0, 1), got ", ransac_confidence);
  MAGIST3R_REQUIRE(min_inliers >= 3, "--loop-inliers must be >= 3, got ", min_inliers);
  MAGIST3R_REQUIRE(min_inlier_ratio >= 0 && min_inlier_ratio <= 1,
                   "LoopVerificationOptions.min_inlier_ratio must be in [0, 1], got ", min_inlier_ratio);
  MAGIST3R_REQUIRE(huber_relative > 0, "LoopVerificationOptions.huber_relative must be > 0, got ", huber_relative);
  MAGIST3R_REQUIRE(depth_tolerance > 0 && depth_tolerance < 1,
                   "LoopVerificationOptions.depth_tolerance must be in (0, 1), got ", depth_tolerance);
  MAGIST3R_REQUIRE(min_depth_consistency >= 0 && min_depth_consistency <= 1,
                   "LoopVerificationOptions.min_depth_consistency must be in [0, 1], got ", min_depth_consistency);
  MAGIST3R_REQUIRE(min_overlap_pixels >= 0, "LoopVerificationOptions.min_overlap_pixels must be >= 0, got ",
                   min_overlap_pixels);
  MAGIST3R_REQUIRE(guided_min_inliers >= 0, "--loop-guided-min-inliers must be >= 0, got ", guided_min_inliers);
  MAGIST3R_REQUIRE(guided_radius_relative > 0 && guided_radius_relative < 1,
                   "LoopVerificationOptions.guided_radius_relative must be in (0, 1), got ", guided_radius_relative);
  MAGIST3R_REQUIRE(guided_max_hamming >= 0 && guided_max_hamming <= 256,
                   "LoopVerificationOptions.guided_max_hamming must be in [0, 256], got ", guided_max_hamming);
  MAGIST3R_REQUIRE(information_effective_points >= 1,
                   "LoopVerificationOptions.information_effective_points must be >= 1, got ",
                   information_effective_points);
}

std::vector<std::pair<int, int>> MatchOrb(const std::vector<OrbDescriptor>& query,
                                          const std::vector<OrbDescriptor>& candidate,
                                          const LoopVerificationOptions& options) {
  std::vector<std::pair<int, int>> matches;
  if (query.empty() || candidate.empty()) return matches;
  const int nc = static_cast<int>(candidate.size());
  std::vector<int> best_q_for_c(nc, -1), best_d_for_c(nc, std::numeric_limits<int>::max());
  std::vector<int> best_c(query.size(), -1);
  std::vector<char> passes(query.size(), 0);
  for (std::size_t q = 0; q < query.size(); ++q) {
    int d1 = std::numeric_limits<int>::max(), d2 = d1, c1 = -1;
    for (int c = 0; c < nc; ++c) {
      const int d = HammingDistance(query[q], candidate[c]);
      if (d < d1) {
        d2 = d1;
        d1 = d;
        c1 = c;
      } else if (d < d2) {
        d2 = d;
      }
      if (d < best_d_for_c[c]) {
        best_d_for_c[c] = d;
        best_q_for_c[c] = static_cast<int>(q);
      }
    }
    best_c[q] = c1;
    passes[q] = d1 <= options.max_hamming_distance &&
                (nc == 1 || d1 < options.match_ratio * static_cast<double>(d2));
  }
  for (std::size_t q = 0; q < query.size(); ++q) {
    if (!passes[q]) continue;
    if (options.mutual && best_q_for_c[best_c[q]] != static_cast<int>(q)) continue;
    matches.emplace_back(static_cast<int>(q), best_c[q]);
  }
  return matches;
}

namespace {

// Correspondences near the model `query_from_candidate`: per query keypoint
// with a point, the candidate keypoint (with a point the model puts within
// `radius` of it) of the nearest descriptor, at most `max_hamming`; a
// candidate keypoint claimed twice goes to the nearer descriptor.
std::vector<std::pair<int, int>> GuidedMatches(const KeyframeFeatures& query, const KeyframeFeatures& candidate,
                                               const Sim3d& query_from_candidate, double radius, int max_hamming) {
  std::vector<Eigen::Vector3d> moved(candidate.points.size());
  for (std::size_t c = 0; c < moved.size(); ++c)
    moved[c] = candidate.points[c].allFinite() ? query_from_candidate * candidate.points[c].cast<double>()
                                              : Eigen::Vector3d::Constant(std::numeric_limits<double>::quiet_NaN());
  const double r2 = radius * radius;
  std::vector<int> owner(candidate.points.size(), -1), owner_d(candidate.points.size(), 257);
  std::vector<int> best(query.points.size(), -1);
  for (std::size_t q = 0; q < query.points.size(); ++q) {
    if (!query.points[q].allFinite()) continue;
    const Eigen::Vector3d pq = query.points[q].cast<double>();
    int bd = max_hamming + 1, bc = -1;
    for (std::size_t c = 0; c < moved.size(); ++c) {
      if (!((moved[c] - pq).squaredNorm() <= r2)) continue;
      const int d = HammingDistance(query.orb.descriptors[q], candidate.orb.descriptors[c]);
      if (d < bd) {
        bd = d;
        bc = static_cast<int>(c);
      }
    }
    if (bc < 0) continue;
    best[q] = bc;
    if (bd < owner_d[bc]) {
      owner_d[bc] = bd;
      owner[bc] = static_cast<int>(q);
    }
  }
  std::vector<std::pair<int, int>> out;
  for (std::size_t q = 0; q < best.size(); ++q)
    if (best[q] >= 0 && owner[best[q]] == static_cast<int>(q)) out.emplace_back(static_cast<int>(q), best[q]);
  return out;
}

// Moves `from`'s coarse depth into `to`'s camera with to_submap_from_from_submap
// and compares it with `to`'s coarse depth (alignment/depth_consistency).
DepthConsistency DenseConsistency(const KeyframeFeatures& from, const KeyframeFeatures& to,
                                  const Sim3d& to_from_from, double tolerance) {
  DepthConsistency c;
  const DepthImage& df = from.coarse_depth;
  if (df.empty() || to.coarse_depth.empty()) return c;
  const Sim3d to_cam_from_from_cam =
      Sim3d(to.submap_from_cam.Inverse()) * to_from_from * Sim3d(from.submap_from_cam);
  for (int v = 0; v < df.height; ++v)
    for (int u = 0; u < df.width; ++u) {
      const float z = df.at(u, v);
      if (!(z > 0)) continue;
      const Eigen::Vector3d p =
          to_cam_from_from_cam * from.coarse_camera.Unproject(Eigen::Vector2d(u, v), z);
      c.Add(CompareWithDepth(p, to.coarse_camera, to.coarse_depth, tolerance));
    }
  return c;
}

}  // namespace

namespace {

// Steps 1-5 on one view of each submap; with a `prior`, step 1 takes the
// guided matches within prior_radius of where the prior puts them instead.
LoopVerification VerifyViewPair(const KeyframeFeatures& query, const KeyframeFeatures& candidate,
                                const LoopVerificationOptions& options, const Sim3d* prior = nullptr,
                                double prior_radius = 0) {
  LoopVerification r;
  r.view_pairs_tried = 1;
  MAGIST3R_CHECK(query.points.size() == query.orb.keypoints.size() &&
                     candidate.points.size() == candidate.orb.keypoints.size(),
                 "KeyframeFeatures: one point per keypoint");
  if (!(query.median_depth > 0)) {
    r.failure = "the query keyframe has no valid depth";
    return r;
  }
  const auto matches = prior ? GuidedMatches(query, candidate, *prior, prior_radius * query.median_depth,
                                             options.guided_max_hamming)
                             : MatchOrb(query.orb.descriptors, candidate.orb.descriptors, options);
  r.num_matches = static_cast<int>(matches.size());
  std::vector<Eigen::Vector3d> src, dst;  // candidate, query
  for (const auto& [q, c] : matches) {
    const Eigen::Vector3f& pq = query.points[q];
    const Eigen::Vector3f& pc = candidate.points[c];
    if (!pq.allFinite() || !pc.allFinite()) continue;
    src.push_back(pc.cast<double>());
    dst.push_back(pq.cast<double>());
  }
  r.num_lifted = static_cast<int>(src.size());
  // (With guided matching a model from fewer matches can still be tried.)
  const int min_lifted = options.guided_min_inliers > 0 ? std::max(3, options.guided_min_inliers)
                                                        : options.min_inliers;
  if (r.num_lifted < min_lifted) {
    r.failure = StrCat("too few matches with 3D points: ", r.num_lifted, " (", r.num_matches,
                       " matches), need ", min_lifted);
    return r;
  }
  const bool metric = query.metric_scale && candidate.metric_scale;
  const double threshold = options.inlier_threshold_relative * query.median_depth;
  RansacOptions ro;
  ro.max_error = threshold;
  ro.max_iterations = options.ransac_max_iterations;
  ro.min_iterations = std::min(50, options.ransac_max_iterations);
  ro.confidence = options.ransac_confidence;
  ro.seed = options.seed;
  Sim3d T;
  std::vector<char> mask;
  if (metric) {
    const auto rr = EstimateRigid3Ransac(src, dst, ro);
    if (!rr.success) {
      r.failure = "RANSAC found no model";
      return r;
    }
    T = Sim3d(rr.model);
    mask = rr.inlier_mask;
  } else {
    const auto rr = EstimateSim3Ransac(src, dst, ro);
    if (!rr.success) {
      r.failure = "RANSAC found no model";
      return r;
    }
    T = rr.model;
    mask = rr.inlier_mask;
  }
  // Refinement on the RANSAC inliers (IRLS with a Huber kernel).
  std::vector<Eigen::Vector3d> in_src, in_dst;
  for (std::size_t i = 0; i < src.size(); ++i)
    if (mask[i]) {
      in_src.push_back(src[i]);
      in_dst.push_back(dst[i]);
    }
  // T from a robust fit (IRLS, Huber) on the correspondences, if it succeeds.
  auto refit = [&](const std::vector<Eigen::Vector3d>& s, const std::vector<Eigen::Vector3d>& d) {
    RobustAlignmentOptions rao;
    rao.huber_threshold = options.huber_relative * query.median_depth;
    if (metric) {
      const auto a = EstimateRigid3Robust(s, d, rao);
      if (a.success) T = Sim3d(a.dst_from_src);
    } else {
      const auto a = EstimateSim3Robust(s, d, rao);
      if (a.success) T = a.dst_from_src;
    }
  };
  if (static_cast<int>(in_src.size()) >= 3) refit(in_src, in_dst);
  // Inliers of T on (src, dst): both ends and the sum of squared residuals.
  std::vector<Eigen::Vector3d> inlier_src, inlier_dst;
  double sq = 0;
  auto count = [&] {
    inlier_src.clear();
    inlier_dst.clear();
    sq = 0;
    const std::vector<double> res = AlignmentResiduals(T, src, dst);
    for (std::size_t i = 0; i < res.size(); ++i)
      if (res[i] <= threshold) {
        inlier_src.push_back(src[i]);
        inlier_dst.push_back(dst[i]);
        sq += res[i] * res[i];
      }
  };
  count();
  int denominator = r.num_lifted;
  // (After a prior's wide matches always: the tight guided matches decide.)
  if (options.guided_min_inliers > 0 &&
      (prior != nullptr || static_cast<int>(inlier_src.size()) < options.min_inliers) &&
      static_cast<int>(inlier_src.size()) >= options.guided_min_inliers && T.scale > 0 && std::isfinite(T.scale)) {
    for (int round = 0; round < 2; ++round) {
      const auto guided = GuidedMatches(query, candidate, T, options.guided_radius_relative * query.median_depth,
                                        options.guided_max_hamming);
      if (static_cast<int>(guided.size()) < 3) break;
      src.clear();
      dst.clear();
      for (const auto& [q, c] : guided) {
        src.push_back(candidate.points[c].cast<double>());
        dst.push_back(query.points[q].cast<double>());
      }
      r.num_guided = static_cast<int>(guided.size());
      denominator = r.num_guided;
      // Robust fit on all of them, then again on its inliers alone.
      refit(src, dst);
      count();
      if (inlier_src.size() >= 3) refit(inlier_src, inlier_dst);
    }
    count();
  }
  r.query_submap_from_candidate_submap = T;
  r.num_inliers = static_cast<int>(inlier_src.size());
  r.inlier_ratio = static_cast<double>(r.num_inliers) / std::max(1, denominator);
  r.rms = r.num_inliers > 0 ? std::sqrt(sq / r.num_inliers) : 0.0;
  r.relative_rms = r.rms / query.median_depth;
  if (r.num_inliers < options.min_inliers) {
    r.failure = StrCat("too few inliers: ", r.num_inliers, " of ", r.num_guided > 0 ? r.num_guided : r.num_lifted,
                       r.num_guided > 0 ? " guided matches" : "", ", need ", options.min_inliers);
    return r;
  }
  if (r.inlier_ratio < options.min_inlier_ratio) {
    r.failure = StrCat("inlier ratio ", r.inlier_ratio, " below ", options.min_inlier_ratio);
    return r;
  }
  if (!(T.scale > 0) || !std::isfinite(T.scale)) {
    r.failure = "degenerate scale";
    return r;
  }
  const std::vector<double> weights(inlier_src.size(), 1.0);
  const double sigma = std::max(r.rms, 1e-3 * query.median_depth);
  r.information = PointAlignmentInformation(T, inlier_src, weights, sigma, options.information_effective_points,
                                            metric);

  CheckLoopDenseConsistency(query, candidate, options, &r);
  return r;
}

}  // namespace

LoopVerification VerifyLoop(const KeyframeFeatures& query, const KeyframeFeatures& candidate,
                            const LoopVerificationOptions& options) {
  options.Check();
  LoopVerification best = VerifyViewPair(query, candidate, options);
  const int nq = query.NumViews(), nc = candidate.NumViews();
  if (best.verified || nq * nc == 1) return best;
  // The keyframes failed: every other pair of views, the most inliers winning.
  const LoopVerification keyframes = best;
  int tried = 1;
  for (int i = 0; i < nq; ++i)
    for (int j = 0; j < nc; ++j) {
      if (i == 0 && j == 0) continue;
      LoopVerification r = VerifyViewPair(query.View(i), candidate.View(j), options);
      ++tried;
      if (!r.verified || (best.verified && r.num_inliers <= best.num_inliers)) continue;
      r.query_view = i;
      r.candidate_view = j;
      best = r;
    }
  if (!best.verified) {
    best = keyframes;
    best.view_pairs_tried = tried;
    best.failure += StrCat(" (the keyframes; no other of ", tried - 1, " view pairs verified either)");
    return best;
  }
  best.view_pairs_tried = tried;
  if (!options.check_all_view_pairs) return best;
  // The winner's estimate against the other pairs of views that overlap,
  // pooled (weighted by the pixels compared): one pair's depth edges and
  // noise may fall under the limit on a true loop, a look-alike place
  // contradicts most of them.
  double agree = 0, compared = 0;
  for (int i = 0; i < nq; ++i)
    for (int j = 0; j < nc; ++j) {
      if (i == best.query_view && j == best.candidate_view) continue;
      LoopVerification c = best;
      CheckLoopDenseConsistency(query.View(i), candidate.View(j), options, &c);
      if (c.overlap_pixels < options.min_overlap_pixels) continue;  // these views do not overlap
      ++best.view_pairs_checked;
      agree += c.depth_consistency * c.overlap_pixels;
      compared += c.overlap_pixels;
    }
  if (compared > 0 && agree / compared < options.min_depth_consistency) {
    best.verified = false;
    best.failure = StrCat("views ", best.query_view, "-", best.candidate_view, " verified, but the other ",
                          best.view_pairs_checked, " pairs of views that overlap contradict the estimate: consistency ",
                          agree / compared, " below ", options.min_depth_consistency);
  }
  return best;
}

LoopVerification VerifyLoopNear(const KeyframeFeatures& query, const KeyframeFeatures& candidate,
                                const Sim3d& prior, double prior_radius_relative,
                                const LoopVerificationOptions& options) {
  options.Check();
  MAGIST3R_REQUIRE(prior_radius_relative > 0 && prior_radius_relative < 1,
                   "VerifyLoopNear: the prior's radius must be in (0, 1) of the query's median depth, got ",
                   prior_radius_relative);
  LoopVerification r = VerifyViewPair(query, candidate, options, &prior, prior_radius_relative);
  r.from_prior = true;
  return r;
}

bool CheckLoopDenseConsistency(const KeyframeFeatures& query, const KeyframeFeatures& candidate,
                               const LoopVerificationOptions& options, LoopVerification* r) {
  const Sim3d& T = r->query_submap_from_candidate_submap;
  r->verified = false;
  const DepthConsistency cq = DenseConsistency(candidate, query, T, options.depth_tolerance);
  const DepthConsistency cc = DenseConsistency(query, candidate, T.Inverse(), options.depth_tolerance);
  r->depth_consistency = std::min(cq.AgreeRatio(), cc.AgreeRatio());
  r->overlap_pixels = static_cast<int>(std::min(cq.Comparable(), cc.Comparable()));
  if (r->overlap_pixels < options.min_overlap_pixels) {
    r->failure = StrCat("the views overlap on ", r->overlap_pixels, " coarse pixels only, need ",
                        options.min_overlap_pixels);
    return false;
  }
  if (r->depth_consistency < options.min_depth_consistency) {
    r->failure = StrCat("the depth maps disagree: consistency ", r->depth_consistency, " below ",
                        options.min_depth_consistency, " (a look-alike place?)");
    return false;
  }
  r->failure.clear();
  r->verified = true;
  return true;
}

}  // namespace magist3r
