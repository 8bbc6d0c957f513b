// How the official MAGiSt3R pipeline places a window from MAGMA's output
// (ZoranGong/magist3r d28279d8: magist3r/sim3.py, utils.py and the placement
// logic of recon.py), torch-free. Constants are the reference's (sim3.py and
// recon.py's CFG); "exact" means the same algorithm, constants and order of
// decisions; the random draws are our generator's, not torch's.
//
// Per window: the window's own VGGT-Omega points (its local frame) are
// registered to MAGMA's prediction of them in the global frame by
// RansacSim3; the result is used when it passes the gates (finite positive
// scale, inlier ratio >= 0.25, mean confidence of the inliers >= 3) and
// agrees with the anchor-frame estimate where there is one (rotation within
// 1.5 degrees, scale within 2 %); otherwise the anchor-frame IRLS Sim(3) is
// used; without one, the window is placed frame by frame from MAGMA's points
// and poses ("perframe").
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "magist3r/geometry/sim3d.h"

namespace magist3r::official {

// sim3.py's constants.
struct RansacSim3Options {
  int hypotheses = 512;
  int sample_size = 4;
  // Points scored per hypothesis (a random subset beyond this).
  int score_points = 20000;
  // Inlier threshold: this fraction of the median distance of the target
  // points (of the scored subset) to their mean.
  double inlier_fraction = 0.02;
  std::uint64_t seed = 42;  // recon.py's CFG['seed']
};

struct Sim3Estimate {
  bool valid = false;  // a finite, positive scale
  Sim3d dst_from_src;
  std::vector<bool> inliers;  // per input point
  double inlier_ratio = 0;
  double threshold = 0;      // the inlier distance used
  std::vector<double> residuals;
};

// weighted_umeyama: Sim(3) minimising sum w |dst - T src|^2 (weights clamped
// at 0 and normalised; a 1e-9 ridge on the covariance).
Sim3d WeightedUmeyama(const std::vector<Eigen::Vector3d>& src, const std::vector<Eigen::Vector3d>& dst,
                      const std::vector<double>& weights);

// ransac_sim3: hypotheses from confidence-weighted 4-point samples (drawn
// with replacement), scored by the confidence of the scored points within the
// threshold; the best one's inliers (all points when fewer than 3 samples'
// worth) give the weighted Umeyama fit.
Sim3Estimate RansacSim3(const std::vector<Eigen::Vector3d>& src, const std::vector<Eigen::Vector3d>& dst,
                        const std::vector<double>& confidence, const RansacSim3Options& options = {});

// irls_sim3: 3 rounds of Cauchy-like reweighting w = 1 / (1 + (r / 2 median(r))^2), then a final fit.
Sim3Estimate IrlsSim3(const std::vector<Eigen::Vector3d>& src, const std::vector<Eigen::Vector3d>& dst);

// recon.py's CFG (the thresholds of the placement).
struct PlacementOptions {
  double min_inlier_ratio = 0.25;
  double min_inlier_conf = 3.0;
  double anchor_rot_tol_deg = 1.5;
  double anchor_scale_tol = 0.02;
  // The anchor estimate needs more than this many confident points.
  int anchor_min_points = 100;
};

// Why a window was placed the way it was (what the run reports per window).
struct GateResult {
  bool passed = false;
  std::string failure;  // the first gate that failed, empty when passed
  double inlier_ratio = 0, inlier_conf = 0;
};

// The gates on RansacSim3's result; `inlier_conf` is the mean MAGMA
// confidence of its inliers (0 without inliers).
GateResult CheckGates(const Sim3Estimate& estimate, double inlier_conf, const PlacementOptions& options = {});

struct AnchorEstimate {
  Sim3d global_from_local;
  double rel_residual = 0;  // median residual / median size of the anchor's global points
};

// The anchor frame (the previous window's last frame, predicted again in this
// window): its points in this window's frame against its stored global points,
// over the top half by confidence; nullopt with too few points.
std::optional<AnchorEstimate> EstimateAnchor(const std::vector<Eigen::Vector3d>& local_points,
                                             const std::vector<double>& local_conf,
                                             const std::vector<Eigen::Vector3d>& global_points,
                                             const PlacementOptions& options = {});

// Rotation (degrees) and scale agreement of two estimates, as recon.py tests it.
bool AnchorAgrees(const Sim3d& ransac, const Sim3d& anchor, const PlacementOptions& options = {},
                  double* rotation_deg = nullptr, double* scale_ratio = nullptr);

enum class Placement { kMagma, kAnchor, kPerFrame };
const char* PlacementName(Placement p);  // "l2w", "anchor", "perframe" as recon.py names them

struct PlacementDecision {
  Placement placement = Placement::kPerFrame;
  Sim3d global_from_local;  // for kMagma and kAnchor
  GateResult gates;
  bool anchor_agrees = true;
  std::string reason;  // a line for the log and the report
};

// recon.py's order: gates and agreement -> l2w; else anchor if any; else perframe.
PlacementDecision DecidePlacement(const Sim3Estimate& ransac, double inlier_conf,
                                  const std::optional<AnchorEstimate>& anchor, const PlacementOptions& options = {});

// utils.top_ratio_mask: the values >= the (1 - ratio) quantile (linear
// interpolation, as torch.quantile).
std::vector<bool> TopRatioMask(const std::vector<double>& values, double ratio);

// utils.get_multiview_scale: the mean distance to the origin of the valid
// points of all views together (>= 1e-8).
double MultiviewScale(const std::vector<const std::vector<Eigen::Vector3f>*>& points,
                      const std::vector<const std::vector<bool>*>& valid);

}  // namespace magist3r::official
