#include "magist3r/frontend/simulated_source.h"

#include <algorithm>
#include <cerrno>
#include <cstdlib>
#include <cmath>
#include <limits>
#include <map>
#include <numeric>
#include <random>

#include <opencv2/imgproc.hpp>

#include "magist3r/frontend/resample.h"
#include "magist3r/util/check.h"
#include "magist3r/util/strings.h"

namespace magist3r {
namespace {

constexpr double kPi = 3.14159265358979323846;

// Weights of the difficulty cues (see the header).
constexpr double kCueTexture = 1.0;
constexpr double kCueGrazing = 1.5;
constexpr double kCueEdge = 1.0;
constexpr double kCueDepth = 0.5;
constexpr double kCuePosition = 0.3;
// Gradient magnitude (3x3 Sobel on 0-255 grey) at which texture counts half.
constexpr double kTextureHalf = 20.0;
// Weight of the per-window part of the per-pixel depth noise against the
// per-frame part.
constexpr double kWindowNoise = 0.3;

std::string JoinNames(const std::vector<std::string>& names) {
  std::string s;
  for (const std::string& n : names) s += (s.empty() ? "" : ", ") + n;
  return s;
}

// FNV-1a: the same on every standard library, unlike std::hash.
std::uint64_t StableHash(const std::string& s) {
  std::uint64_t h = 1469598103934665603ull;
  for (unsigned char c : s) {
    h ^= c;
    h *= 1099511628211ull;
  }
  return h;
}

std::mt19937_64 MakeRng(std::initializer_list<std::uint64_t> parts) {
  std::vector<std::uint32_t> words;
  for (std::uint64_t p : parts) {
    words.push_back(static_cast<std::uint32_t>(p));
    words.push_back(static_cast<std::uint32_t>(p >> 32));
  }
  std::seed_seq seq(words.begin(), words.end());
  return std::mt19937_64(seq);
}

Eigen::Quaterniond RandomRotation(std::mt19937_64& rng, double rms_angle_rad) {
  std::normal_distribution<double> n(0.0, rms_angle_rad / std::sqrt(3.0));
  const Eigen::Vector3d w(n(rng), n(rng), n(rng));
  const double angle = w.norm();
  if (angle < 1e-15) return Eigen::Quaterniond::Identity();
  return Eigen::Quaterniond(Eigen::AngleAxisd(angle, w / angle));
}

Eigen::Quaterniond RotationFromVector(const Eigen::Vector3d& w) {
  const double angle = w.norm();
  if (angle < 1e-15) return Eigen::Quaterniond::Identity();
  return Eigen::Quaterniond(Eigen::AngleAxisd(angle, w / angle));
}

Eigen::Vector3d RandomUnit(std::mt19937_64& rng) {
  std::normal_distribution<double> n(0.0, 1.0);
  Eigen::Vector3d v(n(rng), n(rng), n(rng));
  while (v.norm() < 1e-9) v = Eigen::Vector3d(n(rng), n(rng), n(rng));
  return v.normalized();
}

// A unit-variance Ornstein-Uhlenbeck process over the frame index (one per
// seed, agent and channel), evaluated at `frame`: x_0 ~ N(0, 1), x_{t+1} =
// a x_t + sqrt(1 - a^2) N(0, 1), a = exp(-1 / length).
double RandomWalkAt(std::uint64_t seed, std::uint64_t agent, std::uint64_t channel, int frame,
                    double length) {
  std::mt19937_64 rng = MakeRng({seed, agent, channel, 0x5eedf00dull});
  std::normal_distribution<double> n(0.0, 1.0);
  const double a = std::exp(-1.0 / length), b = std::sqrt(1.0 - a * a);
  double x = n(rng);
  for (int t = 0; t < frame; ++t) x = a * x + b * n(rng);
  return x;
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

// The difficulty of every pixel of one frame from the cues (no error used).
std::vector<float> Difficulty(const DepthImage& depth, const RgbImage& rgb, const PinholeCamera& cam,
                              double median_depth, double position) {
  const int w = depth.width, h = depth.height;
  std::vector<float> out(static_cast<std::size_t>(w) * h, 0.f);
  // Texture: blurred gradient magnitude of the grey image.
  cv::Mat grey(h, w, CV_32F);
  for (int v = 0; v < h; ++v)
    for (int u = 0; u < w; ++u)
      grey.at<float>(v, u) =
          0.299f * rgb.at(u, v, 0) + 0.587f * rgb.at(u, v, 1) + 0.114f * rgb.at(u, v, 2);
  cv::Mat gx, gy, mag;
  cv::Sobel(grey, gx, CV_32F, 1, 0, 3);
  cv::Sobel(grey, gy, CV_32F, 0, 1, 3);
  cv::magnitude(gx, gy, mag);
  cv::GaussianBlur(mag, mag, cv::Size(0, 0), 2.0);
  // Depth edges (a jump of more than 5 % or an invalid neighbour) and the
  // distance to them.
  auto valid = [&](int u, int v) {
    return u >= 0 && v >= 0 && u < w && v < h && depth.at(u, v) > 0 && std::isfinite(depth.at(u, v));
  };
  cv::Mat not_edge(h, w, CV_8U, cv::Scalar(255));
  for (int v = 0; v < h; ++v)
    for (int u = 0; u < w; ++u) {
      if (!valid(u, v)) {
        not_edge.at<std::uint8_t>(v, u) = 0;
        continue;
      }
      const float d = depth.at(u, v);
      for (const auto& [du, dv] : {std::pair{1, 0}, std::pair{-1, 0}, std::pair{0, 1}, std::pair{0, -1}}) {
        if (u + du < 0 || v + dv < 0 || u + du >= w || v + dv >= h) continue;
        if (!valid(u + du, v + dv) || std::abs(depth.at(u + du, v + dv) - d) > 0.05f * d) {
          not_edge.at<std::uint8_t>(v, u) = 0;
          break;
        }
      }
    }
  cv::Mat dist;
  cv::distanceTransform(not_edge, dist, cv::DIST_L2, 3);
  for (int v = 0; v < h; ++v)
    for (int u = 0; u < w; ++u) {
      if (!valid(u, v)) continue;
      const double d = depth.at(u, v);
      // Viewing angle from the surface normal of the neighbouring pixels.
      double grazing = 1.0;
      const int u2 = valid(u + 1, v) ? u + 1 : u - 1, v2 = valid(u, v + 1) ? v + 1 : v - 1;
      if (valid(u2, v) && valid(u, v2)) {
        const Eigen::Vector3d p = cam.Unproject(Eigen::Vector2d(u, v), d);
        const Eigen::Vector3d pu = cam.Unproject(Eigen::Vector2d(u2, v), depth.at(u2, v));
        const Eigen::Vector3d pv = cam.Unproject(Eigen::Vector2d(u, v2), depth.at(u, v2));
        const Eigen::Vector3d n = (pu - p).cross(pv - p);
        if (n.norm() > 0 && p.norm() > 0) grazing = 1.0 - std::abs(n.dot(p)) / (n.norm() * p.norm());
      }
      const double low_texture = kTextureHalf / (kTextureHalf + mag.at<float>(v, u));
      const double near_edge = std::exp(-dist.at<float>(v, u) / 3.0);
      const double far = std::max(0.0, d / median_depth - 1.0);
      out[static_cast<std::size_t>(v) * w + u] =
          static_cast<float>(kCueTexture * low_texture + kCueGrazing * grazing + kCueEdge * near_edge +
                             kCueDepth * far + kCuePosition * position);
    }
  return out;
}

struct FieldRef {
  double SimulatedSourceOptions::*field;
  double min, max;  // inclusive range
};

const std::map<std::string, FieldRef>& DoubleFields() {
  using O = SimulatedSourceOptions;
  static const std::map<std::string, FieldRef> fields = {
      {"scale_log_sigma", {&O::scale_log_sigma, 0, 3}},
      {"depth_sigma", {&O::depth_sigma, 0, 0.2}},
      {"difficulty_gain", {&O::difficulty_gain, 0, 20}},
      {"distortion_amplitude", {&O::distortion_amplitude, 0, 0.45}},
      {"outlier_fraction", {&O::outlier_fraction, 0, 0.5}},
      {"confidence_noise", {&O::confidence_noise, 0, 5}},
      {"rotation_sigma_deg", {&O::rotation_sigma_deg, 0, 30}},
      {"translation_sigma_rel", {&O::translation_sigma_rel, 0, 1}},
      {"focal_sigma", {&O::focal_sigma, 0, 0.3}},
      {"drift_rotation_deg_per_frame", {&O::drift_rotation_deg_per_frame, 0, 1}},
      {"drift_translation_scale", {&O::drift_translation_scale, 0, 0.5}},
      {"drift_depth_bias", {&O::drift_depth_bias, 0, 0.3}},
      {"drift_frames", {&O::drift_frames, 1, 1e5}},
      {"joint_good_overlap", {&O::joint_good_overlap, 0, 1}},
      {"joint_no_overlap", {&O::joint_no_overlap, 0, 1}},
      {"joint_rotation_deg", {&O::joint_rotation_deg, 0, 180}},
      {"joint_translation_rel", {&O::joint_translation_rel, 0, 10}},
  };
  return fields;
}

}  // namespace

SimulatedSourceOptions SimulatedSourceOptions::Preset(const std::string& name, const std::string& what) {
  SimulatedSourceOptions o;  // the defaults are vggt-like
  if (name == "vggt-like") return o;
  if (name == "mild") {
    o.depth_sigma = 0.01;
    o.outlier_fraction = 0.01;
    o.rotation_sigma_deg = 0.3;
    o.translation_sigma_rel = 0.01;
    o.focal_sigma = 0.02;
    o.drift_rotation_deg_per_frame = 0;
    o.drift_translation_scale = 0;
    o.drift_depth_bias = 0;
    return o;
  }
  if (name == "hard") {
    o.depth_sigma = 0.02;
    o.difficulty_gain = 3.0;
    o.distortion_amplitude = 0.05;
    o.outlier_fraction = 0.03;
    o.confidence_noise = 0.5;
    o.rotation_sigma_deg = 1.2;
    o.translation_sigma_rel = 0.04;
    o.focal_sigma = 0.05;
    o.drift_rotation_deg_per_frame = 0.02;
    o.drift_translation_scale = 0.06;
    o.drift_depth_bias = 0.04;
    o.joint_rotation_deg = 25;
    o.joint_translation_rel = 0.5;
    return o;
  }
  ThrowError(what, ": unknown simulated-source preset '", name, "' (expected ", JoinNames(PresetNames()), ")");
}

std::vector<std::string> SimulatedSourceOptions::PresetNames() { return {"mild", "vggt-like", "hard"}; }

std::vector<std::string> SimulatedSourceOptions::FieldNames() {
  std::vector<std::string> names = {"width", "seed"};
  for (const auto& [name, f] : DoubleFields()) names.push_back(name);
  return names;
}

void SimulatedSourceOptions::Set(const std::string& field, const std::string& value, const std::string& what) {
  const std::string v = Trim(value);
  if (field == "width" || field == "seed") {
    char* end = nullptr;
    errno = 0;
    const long long x = std::strtoll(v.c_str(), &end, 10);
    MAGIST3R_REQUIRE(!v.empty() && end && *end == '\0' && errno == 0 && x >= 0 &&
                         (field == "seed" || x <= 8192),
                     what, ": ", field, " must be an integer in [0, ", field == "seed" ? "2^63" : "8192",
                     "], got '", value, "'");
    if (field == "width") width = static_cast<int>(x);
    else seed = static_cast<std::uint64_t>(x);
    return;
  }
  const auto it = DoubleFields().find(field);
  MAGIST3R_REQUIRE(it != DoubleFields().end(), what, ": unknown simulated-source option '", field,
                   "' (expected one of ", JoinNames(FieldNames()), ")");
  char* end = nullptr;
  const double x = std::strtod(v.c_str(), &end);
  MAGIST3R_REQUIRE(!v.empty() && end && *end == '\0' && std::isfinite(x) && x >= it->second.min &&
                       x <= it->second.max,
                   what, ": ", field, " must be a number in [", it->second.min, ", ", it->second.max, "], got '",
                   value, "'");
  this->*(it->second.field) = x;
}

void SimulatedSourceOptions::Check() const {
  MAGIST3R_REQUIRE(width >= 0 && width <= 8192, "simulated source: width must be in [0, 8192], got ", width);
  for (const auto& [name, f] : DoubleFields()) {
    const double v = this->*(f.field);
    MAGIST3R_REQUIRE(std::isfinite(v) && v >= f.min && v <= f.max, "simulated source: ", name,
                     " must be in [", f.min, ", ", f.max, "], got ", v);
  }
  MAGIST3R_REQUIRE(joint_no_overlap <= joint_good_overlap, "simulated source: joint_no_overlap (",
                   joint_no_overlap, ") must not exceed joint_good_overlap (", joint_good_overlap, ")");
}

double GroundTruthViewOverlap(const DepthImage& depth_a, const PinholeCamera& cam_a, const Rigid3d& world_from_a,
                              const DepthImage& depth_b, const PinholeCamera& cam_b, const Rigid3d& world_from_b,
                              int pixel_stride) {
  MAGIST3R_CHECK(pixel_stride >= 1);
  MAGIST3R_CHECK(depth_a.width == cam_a.width && depth_a.height == cam_a.height &&
                 depth_b.width == cam_b.width && depth_b.height == cam_b.height);
  const Rigid3d a_from_b = world_from_a.Inverse() * world_from_b;
  int valid = 0, seen = 0;
  for (int v = 0; v < depth_b.height; v += pixel_stride)
    for (int u = 0; u < depth_b.width; u += pixel_stride) {
      const float d = depth_b.at(u, v);
      if (!(d > 0) || !std::isfinite(d)) continue;
      ++valid;
      const Eigen::Vector3d p = a_from_b * cam_b.Unproject(Eigen::Vector2d(u, v), d);
      if (p.z() <= 1e-6) continue;
      const Eigen::Vector2d px = cam_a.Project(p);
      const int ua = static_cast<int>(std::lround(px.x())), va = static_cast<int>(std::lround(px.y()));
      if (ua < 0 || va < 0 || ua >= depth_a.width || va >= depth_a.height) continue;
      const float da = depth_a.at(ua, va);
      if (da > 0 && std::abs(da - p.z()) <= 0.05 * p.z()) ++seen;
    }
  return valid > 0 ? static_cast<double>(seen) / valid : 0.0;
}

double SpearmanCorrelation(const std::vector<double>& x, const std::vector<double>& y) {
  MAGIST3R_CHECK(x.size() == y.size());
  const std::size_t n = x.size();
  if (n < 2) return 0;
  auto ranks = [n](const std::vector<double>& v) {
    std::vector<std::size_t> idx(n);
    std::iota(idx.begin(), idx.end(), 0);
    std::sort(idx.begin(), idx.end(), [&](std::size_t a, std::size_t b) { return v[a] < v[b]; });
    std::vector<double> r(n);
    for (std::size_t i = 0; i < n;) {
      std::size_t j = i;
      while (j + 1 < n && v[idx[j + 1]] == v[idx[i]]) ++j;
      for (std::size_t k = i; k <= j; ++k) r[idx[k]] = 0.5 * (i + j);  // ties: mean rank
      i = j + 1;
    }
    return r;
  };
  const std::vector<double> rx = ranks(x), ry = ranks(y);
  const double mx = std::accumulate(rx.begin(), rx.end(), 0.0) / n;
  const double my = std::accumulate(ry.begin(), ry.end(), 0.0) / n;
  double sxy = 0, sxx = 0, syy = 0;
  for (std::size_t i = 0; i < n; ++i) {
    sxy += (rx[i] - mx) * (ry[i] - my);
    sxx += (rx[i] - mx) * (rx[i] - mx);
    syy += (ry[i] - my) * (ry[i] - my);
  }
  return sxx > 0 && syy > 0 ? sxy / std::sqrt(sxx * syy) : 0.0;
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
    MAGIST3R_REQUIRE(s.HasGroundTruth(), "source 'simulated' needs ground-truth poses, agent '", s.name(),
                     "' has none (use --source rgbd or vggt)");
  }
  MAGIST3R_REQUIRE(input.depth.size() == n, "source 'simulated' needs ground-truth depth for every frame of agent '",
                   seq.name(), "'");
  const SimulatedSourceOptions& o = options_;

  std::mt19937_64 rng = MakeRng({o.seed, StableHash(seq.name()), static_cast<std::uint64_t>(input.frames[0]),
                                 static_cast<std::uint64_t>(input.window_index), n});
  std::normal_distribution<double> normal(0.0, 1.0);
  std::uniform_real_distribution<double> uniform(0.0, 1.0);

  const double scale = std::exp(o.scale_log_sigma * normal(rng));
  const double focal_factor = 1.0 + o.focal_sigma * normal(rng);

  const PinholeCamera native = seq.Camera();
  const int out_w = o.width > 0 ? o.width : native.width;
  const int out_h =
      o.width > 0
          ? std::max(1, static_cast<int>(std::lround(static_cast<double>(native.height) * out_w / native.width)))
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
  std::vector<Rigid3d> world_from_cam(n), gt_window_from_cam(n);
  for (std::size_t i = 0; i < n; ++i) {
    const AgentSequence& s = input.SequenceOf(i);
    const auto p = s.GroundTruthWorldFromCam(input.frames[i]);
    MAGIST3R_REQUIRE(p.has_value(), "agent '", s.name(), "' has no ground-truth pose for frame ", input.frames[i]);
    world_from_cam[i] = *p;
  }
  const Rigid3d cam0_from_world = world_from_cam[0].Inverse();
  double extent = 0;
  for (std::size_t i = 0; i < n; ++i) {
    Rigid3d p = cam0_from_world * world_from_cam[i];
    p.translation *= scale;
    gt_window_from_cam[i] = p;
    extent = std::max(extent, p.translation.norm());
  }
  extent = std::max(extent, 0.01 * scale);

  // Groups: the frames of each agent, the first frame's agent first.
  std::vector<int> group(n, 0), group_first;
  std::vector<const AgentSequence*> group_seq;
  for (std::size_t i = 0; i < n; ++i) {
    const AgentSequence* s = &input.SequenceOf(i);
    const auto it = std::find(group_seq.begin(), group_seq.end(), s);
    if (it == group_seq.end()) {
      group[i] = static_cast<int>(group_seq.size());
      group_seq.push_back(s);
      group_first.push_back(static_cast<int>(i));
    } else {
      group[i] = static_cast<int>(it - group_seq.begin());
    }
  }
  // Correlated biases of each group, at its first frame.
  const double deg = kPi / 180.0;
  struct Bias {
    Eigen::Vector3d omega = Eigen::Vector3d::Zero();  // rad per frame
    double tau = 0, beta = 0;
  };
  std::vector<Bias> bias(group_seq.size());
  for (std::size_t g = 0; g < group_seq.size(); ++g) {
    const std::uint64_t h = StableHash(group_seq[g]->name());
    const int f0 = input.frames[group_first[g]];
    auto walk = [&](std::uint64_t channel, double sigma) {
      return sigma > 0 ? sigma * RandomWalkAt(o.seed, h, channel, f0, o.drift_frames) : 0.0;
    };
    for (int k = 0; k < 3; ++k) bias[g].omega[k] = walk(k, o.drift_rotation_deg_per_frame * deg);
    bias[g].tau = walk(3, o.drift_translation_scale);
    bias[g].beta = walk(4, o.drift_depth_bias);
  }
  // The extra rigid error of each other agent's group in a joint window, from
  // the ground-truth view overlap of its first frame with frame 0.
  std::vector<Rigid3d> group_error(group_seq.size(), Rigid3d::Identity());
  std::vector<Eigen::Vector3d> group_centre(group_seq.size(), Eigen::Vector3d::Zero());
  for (std::size_t g = 1; g < group_seq.size(); ++g) {
    const int i = group_first[g];
    group_centre[g] = gt_window_from_cam[i].translation;
    const PinholeCamera ca = seq.Camera(), cb = group_seq[g]->Camera();
    const bool sizes_ok = input.depth[0].width == ca.width && input.depth[0].height == ca.height &&
                          input.depth[i].width == cb.width && input.depth[i].height == cb.height;
    MAGIST3R_CHECK(sizes_ok, "simulated source: depth and camera sizes differ");
    const double overlap =
        0.5 * (GroundTruthViewOverlap(input.depth[0], ca, world_from_cam[0], input.depth[i], cb, world_from_cam[i]) +
               GroundTruthViewOverlap(input.depth[i], cb, world_from_cam[i], input.depth[0], ca, world_from_cam[0]));
    Eigen::Quaterniond r = Eigen::Quaterniond::Identity();
    Eigen::Vector3d dt = Eigen::Vector3d::Zero();
    if (overlap < o.joint_no_overlap) {
      r = Eigen::Quaterniond(Eigen::AngleAxisd((20 + 40 * uniform(rng)) * deg, RandomUnit(rng)));
      dt = (0.5 + uniform(rng)) * extent * RandomUnit(rng);
    } else if (overlap < o.joint_good_overlap) {
      const double q = 1.0 - overlap / o.joint_good_overlap;
      r = RandomRotation(rng, o.joint_rotation_deg * q * q * deg);
      const double sig = o.joint_translation_rel * q * q * extent / std::sqrt(3.0);
      dt = Eigen::Vector3d(sig * normal(rng), sig * normal(rng), sig * normal(rng));
    }
    // Turn about the group's first camera, then shift.
    group_error[g] = Rigid3d(r, group_centre[g] + dt - (r * group_centre[g]));
  }

  // The window's median ground-truth depth (for the depth cue and bias).
  std::vector<float> depths;
  for (std::size_t i = 0; i < n; ++i)
    for (std::size_t k = 0; k < input.depth[i].data.size(); k += 7)
      if (input.depth[i].data[k] > 0 && std::isfinite(input.depth[i].data[k])) depths.push_back(input.depth[i].data[k]);
  double median_depth = 1.0;
  if (!depths.empty()) {
    std::nth_element(depths.begin(), depths.begin() + depths.size() / 2, depths.end());
    median_depth = std::max(1e-3f, depths[depths.size() / 2]);
  }

  WindowPrediction out;
  out.metric_scale = false;
  out.frames.resize(n);
  const double log2 = std::log(2.0);
  for (std::size_t i = 0; i < n; ++i) {
    FramePrediction& fp = out.frames[i];
    fp.frame = input.frames[i];
    const PinholeCamera& cam = cams[i];
    fp.camera = cam;
    const int g = group[i];
    const Bias& b = bias[g];
    if (i == 0) {
      fp.window_from_cam = Rigid3d::Identity();
    } else {
      // Drift about the group's first camera, then the independent errors,
      // then the group's joint error.
      const Rigid3d& p = gt_window_from_cam[i];
      const double df = input.frames[i] - input.frames[group_first[g]];
      const Eigen::Quaterniond rb = RotationFromVector(df * b.omega);
      const Eigen::Vector3d c = group_centre[g];
      Rigid3d q(rb * p.rotation, c + (1.0 + b.tau) * (rb * (p.translation - c)));
      const double rot = o.rotation_sigma_deg * deg;
      const double tsig = o.translation_sigma_rel * extent / std::sqrt(3.0);
      const Eigen::Vector3d dt(tsig * normal(rng), tsig * normal(rng), tsig * normal(rng));
      q = Rigid3d(RandomRotation(rng, rot) * q.rotation, q.translation + dt);
      fp.window_from_cam = group_error[g] * q;
    }
    const DepthImage gt_depth = ResizeDepthNearest(input.depth[i], out_w, out_h);
    fp.rgb = ResizeRgbArea(input.rgb[i], out_w, out_h);
    // Cues at the true camera (the one the ground-truth depth belongs to).
    const PinholeCamera true_cam = input.SequenceOf(i).Camera().Scaled(out_w, out_h);
    const double position = n > 1 ? static_cast<double>(i) / (n - 1) : 0.0;
    const std::vector<float> difficulty = Difficulty(gt_depth, fp.rgb, true_cam, median_depth, position);
    const DistortionField field = MakeField(rng, out_w, out_h, o.distortion_amplitude);
    fp.depth = DepthImage(out_w, out_h, 1, 0.f);
    fp.confidence = ConfidenceImage(out_w, out_h, 1, 0.f);
    fp.point_map.assign(static_cast<std::size_t>(out_w) * out_h,
                        Eigen::Vector3f::Constant(std::numeric_limits<float>::quiet_NaN()));
    // The per-pixel draws belong to the frame (a network's error is a
    // function of the image, so the same frame errs alike in every window
    // that holds it); a smaller part, and the distortion field, belong to the
    // window.
    std::mt19937_64 frame_rng =
        MakeRng({o.seed, StableHash(input.SequenceOf(i).name()), static_cast<std::uint64_t>(input.frames[i]),
                 static_cast<std::uint64_t>(out_w), 0xf4a3e5ull});
    // Its own distribution object: std::normal_distribution caches a second
    // draw, which must not leak between the frame's and the window's streams.
    std::normal_distribution<double> frame_normal(0.0, 1.0);
    for (int v = 0; v < out_h; ++v) {
      for (int u = 0; u < out_w; ++u) {
        const float gd = gt_depth.at(u, v);
        if (!(gd > 0) || !std::isfinite(gd)) continue;
        const double h = difficulty[static_cast<std::size_t>(v) * out_w + u];
        const double n_frame = frame_normal(frame_rng), u_outlier = uniform(frame_rng), u_q = uniform(frame_rng);
        const double n_conf = frame_normal(frame_rng);
        const double n_window = normal(rng);
        double rel;
        const double p_outlier = std::min(0.5, o.outlier_fraction * h / 0.5);
        if (u_outlier < p_outlier) {
          // |log q| in [0.1, log 2], either sign.
          const double mag = 0.1 + (log2 - 0.1) * std::abs(2 * u_q - 1);
          rel = std::exp(u_q < 0.5 ? -mag : mag);
        } else {
          const double sigma = o.depth_sigma * (1.0 + o.difficulty_gain * h);
          rel = std::max(0.2, 1.0 + sigma * (n_frame + kWindowNoise * n_window) / std::sqrt(1 + kWindowNoise * kWindowNoise)) *
                (1.0 + (0.5 + 0.5 * h) * field(u, v)) *
                (1.0 + std::clamp(b.beta * (gd / median_depth - 1.0), -0.3, 0.3));
        }
        const double d = scale * gd * rel;
        const double conf = 1.0 + 9.0 * std::exp(-h * std::exp(o.confidence_noise * n_conf));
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
