#include <algorithm>
#include <cmath>
#include <cstdio>
#include <functional>
#include <string>

#include <gtest/gtest.h>

#include "magist3r/util/check.h"

#include "magist3r/frontend/simulated_source.h"
#include "magist3r/testing/testing_scene.h"
#include "magist3r/frontend/resample.h"

namespace magist3r {
namespace {

WindowInput MakeInput(const AgentSequence& seq, std::vector<int> frames, int window_index = 0) {
  WindowInput in;
  in.sequence = &seq;
  in.frames = frames;
  in.window_index = window_index;
  for (int f : frames) {
    in.rgb.push_back(seq.ReadRgb(f));
    in.depth.push_back(seq.ReadDepth(f));
  }
  return in;
}

TEST(SimulatedSource, StatisticsMatchTheModel) {
  testing::BoxRoomOptions ro;
  ro.width = 160;
  ro.height = 120;
  const auto seq = testing::MakeBoxRoomSequence(ro);
  SimulatedSourceOptions so;
  so.width = 0;  // native, so pixels line up with the ground truth
  so.distortion_amplitude = 0.0;
  so.drift_depth_bias = 0.0;
  so.seed = 3;
  SimulatedSource source(so);

  std::vector<double> log_scales;
  int outliers = 0, valid = 0;
  for (int w = 0; w < 40; ++w) {
    const WindowInput in = MakeInput(*seq, {w, w + 3}, w);
    const WindowPrediction p = source.Predict(in);
    ASSERT_EQ(p.frames.size(), 2u);
    EXPECT_FALSE(p.metric_scale);
    // Frame 0 is the window frame.
    EXPECT_LT((p.frames[0].window_from_cam.translation).norm(), 1e-12);
    // Scale from the ratio of predicted to true depth (median over pixels).
    std::vector<double> ratios;
    const DepthImage& gt = in.depth[0];
    for (std::size_t i = 0; i < gt.data.size(); ++i)
      if (gt.data[i] > 0) ratios.push_back(p.frames[0].depth.data[i] / gt.data[i]);
    std::nth_element(ratios.begin(), ratios.begin() + ratios.size() / 2, ratios.end());
    const double s = ratios[ratios.size() / 2];
    log_scales.push_back(std::log(s));
    for (std::size_t i = 0; i < gt.data.size(); ++i) {
      if (!(gt.data[i] > 0)) continue;
      ++valid;
      outliers += std::abs(std::log(p.frames[0].depth.data[i] / (s * gt.data[i]))) > 0.25;
    }
    // Principal point at the centre.
    EXPECT_NEAR(p.frames[0].camera.cx, 0.5 * (ro.width - 1), 1e-9);
  }
  double mean = 0, var = 0;
  for (double l : log_scales) mean += l / log_scales.size();
  for (double l : log_scales) var += (l - mean) * (l - mean) / (log_scales.size() - 1);
  EXPECT_NEAR(std::sqrt(var), 0.3, 0.12);  // 40 draws of N(0, 0.3)
  // Outliers (|log error| > 0.25; noise alone rarely gets there) of the order
  // of outlier_fraction.
  const double rate = static_cast<double>(outliers) / valid;
  EXPECT_GT(rate, 0.3 * so.outlier_fraction);
  EXPECT_LT(rate, 4.0 * so.outlier_fraction);
}

// The confidence comes from cues a network sees, not from the error: it
// still ranks pixels by error, but far from perfectly. Band for the Spearman
// correlation of confidence and -|error|: (0.15, 0.85) for every preset.
TEST(SimulatedSource, ConfidenceIsInformativeButNoOracle) {
  testing::BoxRoomOptions ro;
  ro.width = 160;
  ro.height = 120;
  const auto seq = testing::MakeBoxRoomSequence(ro);
  for (const std::string& preset : SimulatedSourceOptions::PresetNames()) {
    SimulatedSourceOptions so = SimulatedSourceOptions::Preset(preset);
    so.width = 0;
    so.seed = 11;
    SimulatedSource source(so);
    std::vector<double> conf, neg_err;
    for (int w = 0; w < 6; ++w) {
      const WindowInput in = MakeInput(*seq, {3 * w, 3 * w + 2}, w);
      const WindowPrediction p = source.Predict(in);
      // The window scale from frame 0's median depth ratio.
      std::vector<double> ratios;
      for (std::size_t i = 0; i < in.depth[0].data.size(); ++i)
        if (in.depth[0].data[i] > 0) ratios.push_back(p.frames[0].depth.data[i] / in.depth[0].data[i]);
      std::nth_element(ratios.begin(), ratios.begin() + ratios.size() / 2, ratios.end());
      const double s = ratios[ratios.size() / 2];
      for (std::size_t f = 0; f < 2; ++f)
        for (std::size_t i = 0; i < in.depth[f].data.size(); ++i) {
          if (!(in.depth[f].data[i] > 0)) continue;
          conf.push_back(p.frames[f].confidence.data[i]);
          neg_err.push_back(-std::abs(std::log(p.frames[f].depth.data[i] / (s * in.depth[f].data[i]))));
        }
    }
    const double rho = SpearmanCorrelation(conf, neg_err);
    std::vector<double> err(neg_err.size());
    for (std::size_t i = 0; i < err.size(); ++i) err[i] = -neg_err[i];
    std::sort(err.begin(), err.end());
    const double median = err[err.size() / 2];
    std::printf("preset %s: Spearman(confidence, -|error|) = %.3f over %zu pixels; |log depth error| "
                "median %.4f, 75%% %.4f, 90%% %.4f\n",
                preset.c_str(), rho, conf.size(), median, err[err.size() * 3 / 4], err[err.size() * 9 / 10]);
    // Per-pixel depth error after the window's scale: vggt-like within the
    // AbsRel band VGGT reports indoors (a few percent); measured 0.019 mild,
    // 0.023 vggt-like, 0.051 hard.
    if (preset == "vggt-like") {
      EXPECT_GT(median, 0.015);
      EXPECT_LT(median, 0.04);
    }
    EXPECT_GT(rho, 0.15) << preset;
    EXPECT_LT(rho, 0.85) << preset;
  }
}

TEST(SimulatedSource, SpearmanCorrelationOfKnownSeries) {
  EXPECT_NEAR(SpearmanCorrelation({1, 2, 3, 4}, {10, 20, 30, 40}), 1.0, 1e-12);
  EXPECT_NEAR(SpearmanCorrelation({1, 2, 3, 4}, {4, 3, 2, 1}), -1.0, 1e-12);
  // Monotone but not linear: still 1.
  EXPECT_NEAR(SpearmanCorrelation({1, 2, 3, 4, 5}, {1, 8, 27, 64, 1000}), 1.0, 1e-12);
  // Ranks 0,1,2,3 against 1,0,3,2: 1 - 6 * 4 / (4 * 15) = 0.6.
  EXPECT_NEAR(SpearmanCorrelation({1, 2, 3, 4}, {2, 1, 4, 3}), 0.6, 1e-12);
  EXPECT_EQ(SpearmanCorrelation({1}, {2}), 0.0);
}

// Rotation of the last frame of a window against the ground truth, degrees,
// and its axis.
Eigen::Vector3d RotationError(const AgentSequence& seq, const WindowPrediction& p, const WindowInput& in) {
  const Rigid3d gt = seq.GroundTruthWorldFromCam(in.frames[0])->Inverse() *
                     *seq.GroundTruthWorldFromCam(in.frames.back());
  const Eigen::AngleAxisd e(p.frames.back().window_from_cam.rotation * gt.rotation.inverse());
  return e.angle() * 180 / 3.14159265358979 * e.axis();
}

// The correlated errors drift: consecutive windows err alike, windows far
// apart do not, and the drift grows with the frames spanned.
TEST(SimulatedSource, RotationDriftIsCorrelatedOverWindows) {
  testing::BoxRoomOptions ro;
  ro.num_frames = 1200;
  const auto seq = testing::MakeBoxRoomSequence(ro);
  SimulatedSourceOptions so = SimulatedSourceOptions::Preset("mild");
  so.width = 32;
  so.rotation_sigma_deg = 0;
  so.drift_rotation_deg_per_frame = 0.05;
  so.drift_frames = 200;
  auto error_at = [&](int f0, std::uint64_t seed) {
    so.seed = seed;
    SimulatedSource source(so);
    const WindowInput in = MakeInput(*seq, {f0, f0 + 10, f0 + 20}, f0);
    return RotationError(*seq, source.Predict(in), in);
  };
  // Over 30 seeds: windows 5 frames apart against windows 600 apart (the
  // walk's correlation length is 200 frames).
  double near = 0, far = 0, magnitude = 0;
  int count = 0;
  for (std::uint64_t seed = 0; seed < 30; ++seed) {
    const Eigen::Vector3d a = error_at(100, seed), b = error_at(105, seed), c = error_at(700, seed);
    near += (a - b).squaredNorm();
    far += (a - c).squaredNorm();
    magnitude += a.norm();
    ++count;
  }
  // 20 frames at 0.05 deg/frame per axis: about 1.7 degrees.
  EXPECT_GT(magnitude / count, 0.4);
  EXPECT_LT(near, 0.25 * far);
  // Independent per-frame noise alone does not drift: no bias at all.
  so.drift_rotation_deg_per_frame = 0;
  so.seed = 0;
  SimulatedSource flat(so);
  const WindowInput in = MakeInput(*seq, {0, 10, 20}, 0);
  EXPECT_LT(RotationError(*seq, flat.Predict(in), in).norm(), 1e-6);
}

TEST(SimulatedSource, PointMapsAgreeWithDepthAndPose) {
  const auto seq = testing::MakeBoxRoomSequence();
  SimulatedSourceOptions so;
  so.width = 48;
  SimulatedSource source(so);
  const WindowPrediction p = source.Predict(MakeInput(*seq, {0, 2, 4}));
  for (const FramePrediction& f : p.frames) {
    EXPECT_EQ(f.depth.width, 48);
    EXPECT_EQ(f.depth.height, 36);
    for (int v = 0; v < f.depth.height; v += 7)
      for (int u = 0; u < f.depth.width; u += 5) {
        const float d = f.depth.at(u, v);
        if (!(d > 0)) continue;
        const Eigen::Vector3d expected = f.window_from_cam * f.camera.Unproject(Eigen::Vector2d(u, v), d);
        EXPECT_LT((f.point_map[v * 48 + u].cast<double>() - expected).norm(), 1e-4 * d);
      }
  }
}

TEST(SimulatedSource, DeterministicPerSeedAndWindow) {
  const auto seq = testing::MakeBoxRoomSequence();
  SimulatedSourceOptions so;
  so.width = 32;
  SimulatedSource a(so), b(so);
  const auto in = MakeInput(*seq, {0, 1});
  EXPECT_EQ(a.Predict(in).frames[1].depth.data, b.Predict(in).frames[1].depth.data);
  so.seed = 1;
  SimulatedSource c(so);
  EXPECT_NE(a.Predict(in).frames[1].depth.data, c.Predict(in).frames[1].depth.data);
}

TEST(SimulatedSource, JointWindowsMixFramesOfSeveralAgents) {
  testing::BoxRoomOptions a, b;
  a.name = "agent_a";
  b.name = "agent_b";
  b.start_angle = 0.05;  // agent_b walks just behind agent_a: they see the same
  const auto sa = testing::MakeBoxRoomSequence(a);
  const auto sb = testing::MakeBoxRoomSequence(b);
  SimulatedSourceOptions so = SimulatedSourceOptions::Preset("mild");
  so.width = 0;
  so.rotation_sigma_deg = 0;
  so.translation_sigma_rel = 0;
  SimulatedSource source(so);
  WindowInput in = ReadJointWindow({{sa.get(), 3}, {sb.get(), 3}, {sb.get(), 5}},
                                   /*need_depth=*/true, 1000000);
  const PinholeCamera cam = sa->Camera();
  const double overlap = GroundTruthViewOverlap(in.depth[0], cam, *sa->GroundTruthWorldFromCam(3), in.depth[1],
                                                cam, *sb->GroundTruthWorldFromCam(3));
  ASSERT_GT(overlap, so.joint_good_overlap);
  const WindowPrediction p = source.Predict(in);
  ASSERT_EQ(p.frames.size(), 3u);
  // Without pose noise and with a large view overlap the poses are the ground
  // truth of each frame's own sequence in the first frame's camera, up to the
  // window scale.
  const Rigid3d cam0_from_world = sa->GroundTruthWorldFromCam(3)->Inverse();
  const Rigid3d t1 = cam0_from_world * *sb->GroundTruthWorldFromCam(3);
  const Rigid3d t2 = cam0_from_world * *sb->GroundTruthWorldFromCam(5);
  const double s = p.frames[1].window_from_cam.translation.norm() / t1.translation.norm();
  EXPECT_LT(RotationAngle(p.frames[1].window_from_cam.rotation, t1.rotation), 1e-9);
  EXPECT_LT((p.frames[1].window_from_cam.translation - s * t1.translation).norm(), 1e-9);
  EXPECT_LT((p.frames[2].window_from_cam.translation - s * t2.translation).norm(), 1e-9);
  // A list of sequences that does not match the frames is a bug.
  in.frame_sequences.pop_back();
  EXPECT_THROW(source.Predict(in), Error);
}

// Two frames that see nothing in common: the source does not know their
// relative pose, and says something confidently wrong (20-60 degrees off),
// with the confidence of a good prediction.
TEST(SimulatedSource, JointWindowsWithoutCommonViewAreConfidentlyWrong) {
  testing::BoxRoomOptions a, b;
  a.name = "agent_a";
  b.name = "agent_b";
  b.start_angle = 3.14159265358979;  // the other side of the circle, facing away
  const auto sa = testing::MakeBoxRoomSequence(a);
  const auto sb = testing::MakeBoxRoomSequence(b);
  const PinholeCamera cam = sa->Camera();
  SimulatedSourceOptions so = SimulatedSourceOptions::Preset("mild");
  so.width = 0;
  so.rotation_sigma_deg = 0;
  so.translation_sigma_rel = 0;
  int wrong = 0, tried = 0;
  for (int f : {0, 10, 20, 30}) {
    const WindowInput in = ReadJointWindow({{sa.get(), f}, {sb.get(), f}}, true, 1000000);
    const double overlap =
        GroundTruthViewOverlap(in.depth[0], cam, *sa->GroundTruthWorldFromCam(f), in.depth[1], cam,
                               *sb->GroundTruthWorldFromCam(f));
    if (overlap >= so.joint_no_overlap) continue;
    ++tried;
    so.seed = f;
    const WindowPrediction p = SimulatedSource(so).Predict(in);
    const Rigid3d gt = sa->GroundTruthWorldFromCam(f)->Inverse() * *sb->GroundTruthWorldFromCam(f);
    const double angle = RotationAngle(p.frames[1].window_from_cam.rotation, gt.rotation) * 180 / 3.14159265358979;
    EXPECT_GT(angle, 19.9);
    EXPECT_LT(angle, 60.1);
    wrong += angle > 19.9;
    // Confidence as high as for an ordinary frame.
    double mean_conf = 0;
    int nc = 0;
    for (float c : p.frames[1].confidence.data)
      if (c > 0) mean_conf += c, ++nc;
    EXPECT_GT(mean_conf / nc, 2.0);
  }
  EXPECT_GE(tried, 2);
  EXPECT_EQ(wrong, tried);
}

TEST(SimulatedSource, GroundTruthViewOverlapOfKnownViews) {
  const auto seq = testing::MakeBoxRoomSequence();
  const PinholeCamera cam = seq->Camera();
  const DepthImage d0 = seq->ReadDepth(0);
  const Rigid3d p0 = *seq->GroundTruthWorldFromCam(0);
  EXPECT_GT(GroundTruthViewOverlap(d0, cam, p0, d0, cam, p0, 1), 0.99);
  // Turned by 180 degrees about the vertical: nothing in common.
  const Rigid3d back(p0.rotation * Eigen::Quaterniond(Eigen::AngleAxisd(3.14159265358979, Eigen::Vector3d::UnitY())),
                     p0.translation);
  EXPECT_LT(GroundTruthViewOverlap(d0, cam, p0, d0, cam, back, 1), 0.02);
}

TEST(SimulatedSource, PresetsAndFields) {
  const SimulatedSourceOptions mild = SimulatedSourceOptions::Preset("mild");
  const SimulatedSourceOptions like = SimulatedSourceOptions::Preset("vggt-like");
  const SimulatedSourceOptions hard = SimulatedSourceOptions::Preset("hard");
  // The default is vggt-like; the presets order the errors.
  EXPECT_EQ(like.rotation_sigma_deg, SimulatedSourceOptions{}.rotation_sigma_deg);
  EXPECT_LT(mild.rotation_sigma_deg, like.rotation_sigma_deg);
  EXPECT_LT(like.rotation_sigma_deg, hard.rotation_sigma_deg);
  EXPECT_EQ(mild.drift_translation_scale, 0.0);
  EXPECT_GT(hard.drift_translation_scale, like.drift_translation_scale);
  for (const auto& o : {mild, like, hard}) EXPECT_NO_THROW(o.Check());
  auto message = [](const std::function<void()>& fn) {
    try {
      fn();
    } catch (const Error& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  std::string m = message([] { SimulatedSourceOptions::Preset("vggt", "--sim-preset"); });
  EXPECT_NE(m.find("--sim-preset"), std::string::npos) << m;
  EXPECT_NE(m.find("vggt-like"), std::string::npos) << m;
  SimulatedSourceOptions o;
  o.Set("depth_sigma", "0.05");
  EXPECT_EQ(o.depth_sigma, 0.05);
  o.Set("seed", "42");
  EXPECT_EQ(o.seed, 42u);
  m = message([&] { o.Set("depth_sigmaa", "1", "--sim depth_sigmaa=1"); });
  EXPECT_NE(m.find("--sim depth_sigmaa=1"), std::string::npos) << m;
  EXPECT_NE(m.find("drift_frames"), std::string::npos) << m;  // the list of fields
  m = message([&] { o.Set("depth_sigma", "0.5x"); });
  EXPECT_NE(m.find("[0, 0.2]"), std::string::npos) << m;
  m = message([&] { o.Set("drift_frames", "0"); });
  EXPECT_NE(m.find("drift_frames"), std::string::npos) << m;
  m = message([&] { o.Set("width", "-3"); });
  EXPECT_NE(m.find("width"), std::string::npos) << m;
}

TEST(SimulatedSource, BadOptions) {
  SimulatedSourceOptions so;
  so.outlier_fraction = 2;
  EXPECT_THROW(SimulatedSource{so}, Error);
}

}  // namespace
}  // namespace magist3r
