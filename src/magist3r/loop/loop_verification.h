// Geometric verification of a loop candidate between two keyframes:
//  1. ORB matches, query -> candidate, nearest neighbour under the Hamming
//     distance with Lowe's ratio test (and a mutual-nearest check);
//  2. each match lifted to 3D through both keyframes' point maps (each in its
//     own submap's frame); matches without a valid point on both sides drop;
//  3. RANSAC (geometry/ransac.h) with the Sim(3) point estimator (SE(3) when
//     both submaps are metric) on the 3D-3D correspondences; the inlier
//     threshold is relative to the query keyframe's median depth;
//  4. robust Umeyama (Huber IRLS) on the RANSAC inliers, inliers recounted;
//  5. a dense consistency check: each keyframe's coarse depth map, moved by
//     the estimate into the other keyframe's camera, must agree with the depth
//     seen there (free-space violations count against it, occlusions do
//     not). This is what rejects look-alike places: identical textures match
//     consistently on the parts that repeat, but furniture that stands
//     elsewhere cuts through the other view's free space.
// The estimate is `query_submap_from_candidate_submap`: it maps points of the
// candidate's submap frame into the query's submap frame (the "target" of
// alignment/submap_aligner.h is the query, the "source" the candidate), and
// `information` is in the same convention as SubmapAlignment::information.
#pragma once

#include <cstdint>
#include <string>

#include <Eigen/Core>

#include "magist3r/geometry/sim3d.h"
#include "magist3r/loop/orb_features.h"

namespace magist3r {

struct LoopVerificationOptions {
  // Lowe's ratio: best distance < ratio * second best, in (0, 1].
  double match_ratio = 0.8;
  // Matches with a Hamming distance above this are dropped (0..256).
  int max_hamming_distance = 80;
  // Keep only mutual nearest neighbours.
  bool mutual = true;
  // RANSAC inlier threshold |p_query - T p_candidate| relative to the query
  // keyframe's median depth.
  double inlier_threshold_relative = 0.03;
  int ransac_max_iterations = 2000;
  double ransac_confidence = 0.9999;
  std::uint64_t seed = 0;
  // Fewer inliers than this is a failure (>= 3).
  int min_inliers = 25;
  // Fewer inliers than this fraction of the lifted matches is a failure.
  double min_inlier_ratio = 0.25;
  // Huber threshold of the refinement, relative to the query's median depth.
  double huber_relative = 0.02;
  // Dense check: depths agree when |z_moved / z_seen - 1| <= depth_tolerance.
  double depth_tolerance = 0.08;
  // Dense check: agreeing / (agreeing + free-space violations) must reach this
  // in both directions, measured over at least min_overlap_pixels pixels of
  // the coarse depth maps (fewer: the views do not overlap, a failure). True
  // loops contradict on noise and depth edges only (consistency 0.95-1.0 with
  // the simulated source); look-alikes with moved furniture 0.75-0.85.
  double min_depth_consistency = 0.9;
  int min_overlap_pixels = 100;
  // Information matrix: correspondences counted as independent at most.
  int information_effective_points = 200;
  // Guided matching (ORB-SLAM's search by projection after a loop's Sim(3),
  // here in 3D): when RANSAC's model has fewer than min_inliers but at least
  // guided_min_inliers inliers, every query keypoint with a point is matched
  // again against the candidate keypoints whose points the model puts within
  // guided_radius_relative (of the query's median depth) of it, the nearest
  // descriptor up to guided_max_hamming winning; the model is refined on
  // those and the inliers counted again (twice). At wide baselines or low
  // resolution the ratio test keeps few of the true matches; a wrong model
  // finds few matches near it, and the dense check still follows.
  // guided_min_inliers 0: off. 6 on the tuning split (docs/benchmarks.md,
  // "Linking"): 46 -> 52 of 68 agents in the world frame, aria-like coverage
  // 33 -> 71 %, inter-agent loop precision 98 -> 92 % in the office, no
  // false link on the look-alike scenes.
  int guided_min_inliers = 6;
  double guided_radius_relative = 0.05;
  int guided_max_hamming = 100;
  // With several views per submap (OrbOptions::views): the keyframes are
  // tried first, and a verified pair of keyframes is the result, as with one
  // view. When they fail, every other pair of views is tried, the verified
  // pair with the most inliers winning; its estimate must then also pass the
  // dense check pooled over every other pair of views that overlaps on at
  // least min_overlap_pixels (a look-alike place contradicts somewhere).
  bool check_all_view_pairs = true;

  // Throws magist3r::Error naming the bad field.
  void Check() const;
};

struct LoopVerification {
  bool verified = false;
  std::string failure;  // why not (empty when verified)
  // Maps candidate-submap points into the query submap's frame.
  Sim3d query_submap_from_candidate_submap;
  // The estimate came from a registration of the two submaps' clouds (the
  // map server's cloud verification), not from feature matches.
  bool from_clouds = false;
  // Verified from matches near a prior (VerifyLoopNear), not from the ratio test.
  bool from_prior = false;
  // The views the estimate came from (KeyframeFeatures::View; 0 0: the
  // keyframes), how many view pairs were tried, and how many pairs the
  // all-pairs dense check compared.
  int query_view = 0;
  int candidate_view = 0;
  int view_pairs_tried = 0;
  int view_pairs_checked = 0;
  int num_matches = 0;  // after the ratio test
  int num_lifted = 0;   // with a valid 3D point on both sides
  int num_inliers = 0;
  int num_guided = 0;       // correspondences of the guided matching (0: not run)
  double inlier_ratio = 0;  // num_inliers / num_lifted (num_guided when it ran)
  double rms = 0;           // RMS of the inliers, query submap units
  double relative_rms = 0;  // rms / query median depth
  // Dense consistency, the smaller of the two directions, and the pixels it
  // was measured on (the smaller count).
  double depth_consistency = 0;
  int overlap_pixels = 0;
  // Inverse covariance in the tangent of geometry/lie.h (right perturbation
  // query_submap_from_candidate_submap * Exp(d), d = [rho, phi, sigma]), as
  // alignment's PointAlignmentInformation computes it.
  Eigen::Matrix<double, 7, 7> information = Eigen::Matrix<double, 7, 7>::Zero();
};

// Descriptor matches query -> candidate after the ratio (and mutual) test:
// pairs (query keypoint, candidate keypoint).
std::vector<std::pair<int, int>> MatchOrb(const std::vector<OrbDescriptor>& query,
                                          const std::vector<OrbDescriptor>& candidate,
                                          const LoopVerificationOptions& options);

// Step 5 alone, for an estimate found some other way (the map server's
// registration of the two submaps' clouds): the dense check of
// r->query_submap_from_candidate_submap, both ways. Sets depth_consistency,
// overlap_pixels, verified and failure (cleared when it passes).
bool CheckLoopDenseConsistency(const KeyframeFeatures& query, const KeyframeFeatures& candidate,
                               const LoopVerificationOptions& options, LoopVerification* r);

// Failures are results, not exceptions (options are checked and throw).
// With several views a side, see LoopVerificationOptions::check_all_view_pairs.
LoopVerification VerifyLoop(const KeyframeFeatures& query, const KeyframeFeatures& candidate,
                            const LoopVerificationOptions& options);

// Verification near a prior estimate (the map server's loop proposals: where
// a waiting loop puts the candidate's side): step 1 takes, per query keypoint
// with a point, the candidate keypoint of the nearest descriptor (at most
// guided_max_hamming) among those whose points the prior puts within
// prior_radius_relative of the query's median depth, instead of the ratio
// test. RANSAC then estimates a model from those matches alone; with
// guided_min_inliers > 0, guided matching at guided_radius_relative around
// that model decides the inliers (else the wide matches do), and the same
// gates and dense check follow. The keyframes only (view 0 of each side).
// At wide baselines the ratio test keeps few true matches; a prior within the
// radius finds more of them, a prior far off finds none.
LoopVerification VerifyLoopNear(const KeyframeFeatures& query, const KeyframeFeatures& candidate,
                                const Sim3d& prior, double prior_radius_relative,
                                const LoopVerificationOptions& options);

}  // namespace magist3r
