#include "magist3r/frontend/simulated_source.h"

#include <cmath>
#include <functional>
#include <limits>
#include <random>

#include "magist3r/frontend/resample.h"
#include "magist3r/util/check.h"

namespace magist3r {
namespace {

constexpr double kPi = 3.14159265358979323846;

Eigen::Quaterniond RandomRotation(std::mt19937_64& rng, double rms_angle_rad) {
  std::normal_distribution<double> n(0.0, rms_angle_rad / std::sqrt(3.0));
  const Eigen::Vector3d w(n(rng), n(rng), n(rng));
  const double angle = w.norm();
  if (angle < 1e-15) return Eigen::Quaterniond::Identity();
  return Eigen::Quaterniond(Eigen::AngleAxisd(angle, w / angle));
}

// A smooth field over the image with peak |value| = amplitude.
struct DistortionField {
  double kx[3], ky[3], phase[3], weight[3];
  double amplitude = 0;
  double norm = 1;
  double operator()(double u, double v) const {
    double s = 0;
    for (int k = 0; k < 3; ++k) s += weight[k] * std::sin(kx[k] * u + ky[k] * v + phase[k]);
    return amplitude * s / norm;
  }
};

DistortionField MakeField(std::mt19937_64& rng, int w, int h, double amplitude) {
  std::uniform_real_distribution<double> cycles(0.5, 1.5), angle(0, 2 * kPi), wt(0.5, 1.0);
  DistortionField f;
  f.amplitude = amplitude;
  f.norm = 0;
  for (int k = 0; k < 3; ++k) {
    const double c = cycles(rng), dir = angle(rng);
    f.kx[k] = 2 * kPi * c * std::cos(dir) / w;
    f.ky[k] = 2 * kPi * c * std::sin(dir) / h;
    f.phase[k] = angle(rng);
    f.weight[k] = wt(rng);
    f.norm += f.weight[k];
  }
  return f;
}

}  // namespace

void SimulatedSourceOptions::Check() const {
  MAGIST3R_REQUIRE(width >= 0, "simulated source: option width must be >= 0, got ", width);
  auto nonneg = [](double v, const char* name) {
    MAGIST3R_REQUIRE(std::isfinite(v) && v >= 0, "simulated source: option ", name,
                     " must be finite and >= 0, got ", v);
  };
  nonneg(scale_log_sigma, "scale_log_sigma");
  nonneg(depth_sigma, "depth_sigma");
  nonneg(distortion_amplitude, "distortion_amplitude");
  nonneg(rotation_sigma_deg, "rotation_sigma_deg");
  nonneg(translation_sigma_rel, "translation_sigma_rel");
  nonneg(focal_sigma, "focal_sigma");
  MAGIST3R_REQUIRE(outlier_fraction >= 0 && outlier_fraction <= 1,
                   "simulated source: option outlier_fraction must be in [0,1], got ",
                   outlier_fraction);
  MAGIST3R_REQUIRE(outlier_confident_fraction >= 0 && outlier_confident_fraction <= 1,
                   "simulated source: option outlier_confident_fraction must be in [0,1], got ",
                   outlier_confident_fraction);
  MAGIST3R_REQUIRE(confidence_scale > 0, "simulated source: option confidence_scale must be > 0");
  MAGIST3R_REQUIRE(distortion_amplitude < 0.5 && depth_sigma < 0.3,
                   "simulated source: depth_sigma/distortion_amplitude too large to keep depth "
                   "positive");
}

SimulatedSource::SimulatedSource(const SimulatedSourceOptions& options) : options_(options) {
  options_.Check();
}

WindowPrediction SimulatedSource::Predict(const WindowInput& input) {
  const std::size_t n = input.frames.size();
  MAGIST3R_CHECK(n >= 1 && input.rgb.size() == n);
  MAGIST3R_REQUIRE(input.frame_sequences.empty() || input.frame_sequences.size() == n,
                 "simulated source: frame_sequences must list one sequence per frame");
  const AgentSequence& seq = input.SequenceOf(0);
  for (std::size_t i = 0; i < n; ++i) {
    const AgentSequence& s = input.SequenceOf(i);
    MAGIST3R_REQUIRE(s.HasGroundTruth(), "source 'simulated' needs ground-truth poses, agent '",
                     s.name(), "' has none (use --source rgbd or vggt)");
  }
  MAGIST3R_REQUIRE(input.depth.size() == n,
                   "source 'simulated' needs ground-truth depth for every frame of agent '",
                   seq.name(), "'");

  std::seed_seq seeds{static_cast<std::uint64_t>(options_.seed),
                      static_cast<std::uint64_t>(std::hash<std::string>{}(seq.name())),
                      static_cast<std::uint64_t>(input.window_index)};
  std::mt19937_64 rng(seeds);
  std::normal_distribution<double> normal(0.0, 1.0);
  std::uniform_real_distribution<double> uniform(0.0, 1.0);

  const double scale = std::exp(options_.scale_log_sigma * normal(rng));
  const double focal_factor = 1.0 + options_.focal_sigma * normal(rng);

  const PinholeCamera native = seq.Camera();
  const int out_w = options_.width > 0 ? options_.width : native.width;
  const int out_h = options_.width > 0
                        ? std::max(1, static_cast<int>(std::lround(static_cast<double>(native.height) *
                                                                   out_w / native.width)))
                        : native.height;
  // Each frame's camera (a joint window may mix agents with different
  // cameras): the true one at the output size, one focal error for the window,
  // the principal point at the centre.
  std::vector<PinholeCamera> cams(n);
  for (std::size_t i = 0; i < n; ++i) {
    cams[i] = input.SequenceOf(i).Camera().Scaled(out_w, out_h);
    cams[i].fx *= focal_factor;
    cams[i].fy *= focal_factor;
    cams[i].cx = 0.5 * (out_w - 1);
    cams[i].cy = 0.5 * (out_h - 1);
  }

  // Ground-truth poses in the window frame, scaled.
  std::vector<Rigid3d> gt_window_from_cam(n);
  const auto world_from_cam0 = seq.GroundTruthWorldFromCam(input.frames[0]);
  MAGIST3R_REQUIRE(world_from_cam0.has_value(), "agent '", seq.name(),
                   "' has no ground-truth pose for frame ", input.frames[0]);
  const Rigid3d cam0_from_world = world_from_cam0->Inverse();
  double extent = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const AgentSequence& s = input.SequenceOf(i);
    const auto world_from_cam = s.GroundTruthWorldFromCam(input.frames[i]);
    MAGIST3R_REQUIRE(world_from_cam.has_value(), "agent '", s.name(),
                     "' has no ground-truth pose for frame ", input.frames[i]);
    Rigid3d p = cam0_from_world * *world_from_cam;
    p.translation *= scale;
    gt_window_from_cam[i] = p;
    extent = std::max(extent, p.translation.norm());
  }
  extent = std::max(extent, 0.01 * scale);

  WindowPrediction out;
  out.metric_scale = false;
  out.frames.resize(n);
  for (std::size_t i = 0; i < n; ++i) {
    FramePrediction& fp = out.frames[i];
    fp.frame = input.frames[i];
    const PinholeCamera& cam = cams[i];
    fp.camera = cam;
    if (i == 0) {
      fp.window_from_cam = Rigid3d::Identity();
    } else {
      const double rot = options_.rotation_sigma_deg * kPi / 180.0;
      const double tsig = options_.translation_sigma_rel * extent / std::sqrt(3.0);
      const Eigen::Vector3d dt(tsig * normal(rng), tsig * normal(rng), tsig * normal(rng));
      fp.window_from_cam = Rigid3d(RandomRotation(rng, rot) * gt_window_from_cam[i].rotation,
                                   gt_window_from_cam[i].translation + dt);
    }
    const DepthImage gt_depth = ResizeDepthNearest(input.depth[i], out_w, out_h);
    fp.rgb = ResizeRgbArea(input.rgb[i], out_w, out_h);
    const DistortionField field = MakeField(rng, out_w, out_h, options_.distortion_amplitude);
    fp.depth = DepthImage(out_w, out_h, 1, 0.f);
    fp.confidence = ConfidenceImage(out_w, out_h, 1, 0.f);
    fp.point_map.assign(static_cast<std::size_t>(out_w) * out_h,
                        Eigen::Vector3f::Constant(std::numeric_limits<float>::quiet_NaN()));
    const double log2 = std::log(2.0);
    for (int v = 0; v < out_h; ++v) {
      for (int u = 0; u < out_w; ++u) {
        const float g = gt_depth.at(u, v);
        if (!(g > 0) || !std::isfinite(g)) continue;
        double rel;
        const bool outlier = uniform(rng) < options_.outlier_fraction;
        if (outlier) {
          double lq;
          do {
            lq = (2 * uniform(rng) - 1) * log2;
          } while (std::abs(lq) < 0.1);
          rel = std::exp(lq);
        } else {
          rel = (1.0 + options_.depth_sigma * normal(rng)) * (1.0 + field(u, v));
        }
        const double d = scale * g * rel;
        const double err = std::abs(rel - 1.0);
        const double conf_err =
            outlier && uniform(rng) < options_.outlier_confident_fraction ? 0.0 : err;
        const double conf =
            1.0 + 9.0 * std::exp(-conf_err / options_.confidence_scale) * (0.7 + 0.3 * uniform(rng));
        fp.depth.at(u, v) = static_cast<float>(d);
        fp.confidence.at(u, v) = static_cast<float>(conf);
        fp.point_map[static_cast<std::size_t>(v) * out_w + u] =
            (fp.window_from_cam * cam.Unproject(Eigen::Vector2d(u, v), d)).cast<float>();
      }
    }
  }
  return out;
}

}  // namespace magist3r
