#include <cmath>

#include <Eigen/Eigenvalues>

#include <gtest/gtest.h>

#include "magist3r/util/check.h"

#include "magist3r/alignment/ricp_aligner.h"
#include "magist3r/alignment/submap_aligner.h"
#include "magist3r/frontend/simulated_source.h"
#include "magist3r/testing/testing_scene.h"
#include "magist3r/frontend/window.h"
#include "magist3r/geometry/lie.h"

// These tests check the mechanics under the `mild` error model of the simulated
// source (no drifting biases), against bounds derived for it; the default
// `vggt-like` model is exercised end to end in tests/e2e.
namespace magist3r {
namespace {

struct Pair {
  Submap a, b;
  Sim3d true_a_from_b;  // from ground truth and the sources' scales
};

// Two consecutive windows sharing `overlap` frames, from the simulated source.
Pair MakePair(const AgentSequence& seq, int overlap, SimulatedSourceOptions so) {
  WindowOptions wo;
  wo.frame_stride = 2;
  wo.window_size = 6;
  wo.overlap = overlap;
  const auto windows = PlanWindows(seq.NumFrames(), wo);
  SimulatedSource source(so);
  Submap subs[2];
  for (int k = 0; k < 2; ++k) {
    WindowInput in;
    in.sequence = &seq;
    in.frames = windows[k].frames;
    in.window_index = k;
    for (int f : in.frames) {
      in.rgb.push_back(seq.ReadRgb(f));
      in.depth.push_back(seq.ReadDepth(f));
    }
    std::vector<int> keep(in.frames.begin(), in.frames.end());
    subs[k] = BuildSubmap(source.Predict(in), windows[k], seq, keep, SubmapOptions(), k);
  }
  // The truth: submap frame k = first camera of window k, scaled by s_k. The
  // scale is recovered from the first frame's depth against the ground truth.
  auto scale_of = [&](const Submap& s, int frame) {
    const DenseFrame* d = s.Dense(frame);
    const DepthImage gt = seq.ReadDepth(frame);
    // Nearest-neighbour resampled ground truth at the submap's resolution.
    std::vector<double> r;
    for (int v = 0; v < d->depth.height; ++v)
      for (int u = 0; u < d->depth.width; ++u) {
        const int x = std::min(gt.width - 1, static_cast<int>((u + 0.5) * gt.width / d->depth.width));
        const int y = std::min(gt.height - 1, static_cast<int>((v + 0.5) * gt.height / d->depth.height));
        if (d->depth.at(u, v) > 0) r.push_back(d->depth.at(u, v) / gt.at(x, y));
      }
    std::nth_element(r.begin(), r.begin() + r.size() / 2, r.end());
    return r[r.size() / 2];
  };
  const double sa = scale_of(subs[0], windows[0].frames[0]);
  const double sb = scale_of(subs[1], windows[1].frames[0]);
  const Rigid3d wa = *seq.GroundTruthWorldFromCam(windows[0].frames[0]);
  const Rigid3d wb = *seq.GroundTruthWorldFromCam(windows[1].frames[0]);
  const Rigid3d a_from_b = wa.Inverse() * wb;
  // p_a = sa * (R p_b / sb + t)
  Pair p{std::move(subs[0]), std::move(subs[1]),
         Sim3d(sa / sb, a_from_b.rotation, sa * a_from_b.translation)};
  return p;
}

double RelativeTranslationError(const Sim3d& est, const Sim3d& truth, double ref) {
  return (est.translation - truth.translation).norm() / ref;
}

TEST(OverlapAligner, RecoversTheSim3BetweenWindows) {
  const auto seq = testing::MakeBoxRoomSequence();
  SimulatedSourceOptions so = SimulatedSourceOptions::Preset("mild");
  so.width = 64;
  so.seed = 11;
  const Pair p = MakePair(*seq, 1, so);
  auto aligner = CreateSubmapAligner("overlap", AlignerOptions());
  const SubmapAlignment r = aligner->Align(p.a, p.b);
  ASSERT_TRUE(r.success) << r.failure;
  // Scale 4.4 % and translation 3.5 % off, measured under the cue-driven mild
  // model (errors grow on plain walls, grazing floors and edges, and each
  // window distorts the shared frame its own way); under 2 % with the old
  // model.
  EXPECT_NEAR(r.target_from_source.scale / p.true_a_from_b.scale, 1.0, 0.06);
  EXPECT_LT(RotationAngle(r.target_from_source.rotation, p.true_a_from_b.rotation), 1.0 * M_PI / 180);
  EXPECT_LT(RelativeTranslationError(r.target_from_source, p.true_a_from_b, p.a.median_depth), 0.05);
  EXPECT_GT(r.num_inliers, 500);
  // Information is symmetric positive definite.
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, 7, 7>> eig(r.information);
  EXPECT_GT(eig.eigenvalues().minCoeff(), 0);
}

TEST(OverlapAligner, AFewGrossDepthOutliersDoNotFailTheMergeButAPoorFitDoes) {
  const auto seq = testing::MakeBoxRoomSequence();
  SimulatedSourceOptions so = SimulatedSourceOptions::Preset("mild");
  so.width = 64;
  so.seed = 11;
  Pair p = MakePair(*seq, 1, so);
  // 5 % of the source's pixels 60 % too far, as a point map's outliers are.
  for (DenseFrame& f : p.b.dense)
    for (std::size_t i = 0; i < f.point_map.size(); i += 20) f.point_map[i] *= 1.6f;
  auto trimmed = CreateSubmapAligner("overlap", AlignerOptions())->Align(p.a, p.b);
  ASSERT_TRUE(trimmed.success) << trimmed.failure;
  EXPECT_LT(RelativeTranslationError(trimmed.target_from_source, p.true_a_from_b, p.a.median_depth), 0.05);
  EXPECT_LT(trimmed.relative_rms, 0.05);
  // The RMS over every correspondence is the outliers' alone: a failure.
  AlignerOptions all;
  all.rms_keep = 1;
  const auto untrimmed = CreateSubmapAligner("overlap", all)->Align(p.a, p.b);
  EXPECT_FALSE(untrimmed.success);
  EXPECT_NE(untrimmed.failure.find("residual too large"), std::string::npos) << untrimmed.failure;
  // A fit that is poor everywhere still fails: every pixel of the shared
  // frame 15-45 % off, in a pattern no Sim(3) absorbs.
  for (DenseFrame& f : p.b.dense)
    for (std::size_t i = 0; i < f.point_map.size(); ++i)
      f.point_map[i] *= 1.0f + 0.3f * static_cast<float>((i * 7919) % 3) / 2.0f - 0.15f;
  const auto poor = CreateSubmapAligner("overlap", AlignerOptions())->Align(p.a, p.b);
  EXPECT_FALSE(poor.success);
  AlignerOptions bad;
  bad.rms_keep = 0;
  EXPECT_THROW(bad.Check(), Error);
}

TEST(OverlapAligner, FailsWithoutSharedFrames) {
  const auto seq = testing::MakeBoxRoomSequence();
  SimulatedSourceOptions so = SimulatedSourceOptions::Preset("mild");
  so.width = 32;
  Pair p = MakePair(*seq, 1, so);
  p.b.dense.clear();
  auto aligner = CreateSubmapAligner("overlap", AlignerOptions());
  const SubmapAlignment r = aligner->Align(p.a, p.b);
  EXPECT_FALSE(r.success);
  EXPECT_NE(r.failure.find("share no frame"), std::string::npos);
}

TEST(OverlapAligner, TooFewCorrespondencesIsAFailure) {
  const auto seq = testing::MakeBoxRoomSequence();
  SimulatedSourceOptions so = SimulatedSourceOptions::Preset("mild");
  so.width = 32;
  Pair p = MakePair(*seq, 1, so);
  AlignerOptions ao;
  ao.min_correspondences = 100000;
  auto aligner = CreateSubmapAligner("overlap", ao);
  const SubmapAlignment r = aligner->Align(p.a, p.b);
  EXPECT_FALSE(r.success);
  EXPECT_NE(r.failure.find("too few"), std::string::npos);
}

TEST(RicpAligner, AlignsOverlappingSubmapsButLessAccuratelyThanOverlap) {
  const auto seq = testing::MakeBoxRoomSequence();
  SimulatedSourceOptions so = SimulatedSourceOptions::Preset("mild");
  so.width = 96;
  so.seed = 5;
  const Pair p = MakePair(*seq, 3, so);
  auto overlap = CreateSubmapAligner("overlap", AlignerOptions());
  AlignerOptions ao;
  ao.ricp_max_iterations = 20000;
  auto ricp = CreateSubmapAligner("ricp", ao);
  const SubmapAlignment ro_ = overlap->Align(p.a, p.b);
  const SubmapAlignment rr = ricp->Align(p.a, p.b);
  ASSERT_TRUE(ro_.success) << ro_.failure;
  const double e_overlap = RelativeTranslationError(ro_.target_from_source, p.true_a_from_b, p.a.median_depth);
  const double e_ricp = rr.success ? RelativeTranslationError(rr.target_from_source, p.true_a_from_b, p.a.median_depth)
                                   : 1e9;
  EXPECT_LT(e_overlap, e_ricp);
}

// A loop's feature estimate a few degrees and centimetres off: ICP on the two
// clouds brings it back near the truth; a refinement that would move it
// further than the gates allow is refused and says so.
TEST(RefineAlignmentIcp, BringsAPerturbedEstimateBackAndRefusesToMoveFar) {
  const auto seq = testing::MakeBoxRoomSequence();
  SimulatedSourceOptions so = SimulatedSourceOptions::Preset("mild");
  so.width = 96;
  so.seed = 5;
  const Pair p = MakePair(*seq, 3, so);
  const double ref = p.a.median_depth;
  const Sim3d perturbation(1.03, Eigen::Quaterniond(Eigen::AngleAxisd(4 * M_PI / 180,
                                                                      Eigen::Vector3d(1, 2, 0.5).normalized())),
                           Eigen::Vector3d(0.04, -0.03, 0.02) * ref);
  const Sim3d initial = perturbation * p.true_a_from_b;
  auto rotation_error = [&](const Sim3d& s) {
    return (s.rotation * p.true_a_from_b.rotation.conjugate()).vec().norm() * 2 * 180 / M_PI;
  };
  const double e0 = RelativeTranslationError(initial, p.true_a_from_b, ref);
  IcpRefineOptions o;
  const SubmapAlignment r = RefineAlignmentIcp(p.a, p.b, initial, o);
  ASSERT_TRUE(r.success) << r.failure;
  const double e1 = RelativeTranslationError(r.target_from_source, p.true_a_from_b, ref);
  // The clouds' own best fit is not the truth (the overlap aligner on the
  // shared frames: 0.54 degrees, 1.9 % of the depth); from 4 degrees and
  // 5.7 % point-to-plane ICP reaches 1.6 degrees and 5.0 % (the scale, 3 %
  // off, is the initial one; 1.5 degrees and 3.4 % without it).
  EXPECT_GT(rotation_error(initial), 3.9);
  EXPECT_LT(rotation_error(r.target_from_source), 2.0);
  EXPECT_LT(e1, 0.9 * e0) << "initial " << e0 << ", refined " << e1;
  EXPECT_NEAR(r.target_from_source.scale, initial.scale, 1e-9 * initial.scale);
  EXPECT_GT(r.information.trace(), 0);
  EXPECT_GE(r.num_inliers, o.min_correspondences);

  IcpRefineOptions tight = o;
  tight.max_rotation_deg = 2;
  const SubmapAlignment refused = RefineAlignmentIcp(p.a, p.b, initial, tight);
  EXPECT_FALSE(refused.success);
  EXPECT_NE(refused.failure.find("moved the estimate too far"), std::string::npos) << refused.failure;

  IcpRefineOptions bad = o;
  bad.final_voxel_relative = 2 * bad.voxel_relative;
  try {
    RefineAlignmentIcp(p.a, p.b, initial, bad);
    ADD_FAILURE() << "bad options accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("final_voxel_relative"), std::string::npos) << e.what();
  }
}

TEST(CreateSubmapAligner, UnknownNameIsAnError) {
  try {
    CreateSubmapAligner("magic", AlignerOptions());
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("--align"), std::string::npos);
  }
}

TEST(PointAlignmentInformation, MatchesNumericalGaussNewton) {
  // H = J^T J / sigma^2 with J from finite differences of T * Exp(d) * p.
  const Sim3d T(1.3, Eigen::Quaterniond(Eigen::AngleAxisd(0.3, Eigen::Vector3d(1, 2, 0).normalized())),
                Eigen::Vector3d(0.2, -0.1, 0.5));
  std::vector<Eigen::Vector3d> pts = {{1, 0, 2}, {0, 1, 3}, {-1, 0.5, 2.5}, {0.3, -0.7, 1.5}};
  std::vector<double> w(pts.size(), 1.0);
  const auto H = PointAlignmentInformation(T, pts, w, 0.5, 1000, false);
  Eigen::Matrix<double, 7, 7> Hn = Eigen::Matrix<double, 7, 7>::Zero();
  for (const auto& p : pts) {
    Eigen::Matrix<double, 3, 7> J;
    for (int k = 0; k < 7; ++k) {
      Eigen::Matrix<double, 7, 1> d = Eigen::Matrix<double, 7, 1>::Zero();
      d[k] = 1e-6;
      J.col(k) = ((T * Sim3Exp(d)) * p - (T * Sim3Exp(-d)) * p) / 2e-6;
    }
    Hn += J.transpose() * J / 0.25;
  }
  EXPECT_LT((H - Hn).norm() / Hn.norm(), 1e-6);
}

}  // namespace
}  // namespace magist3r
