#include "magist3r/training/magma_samples.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>

#include "magist3r/geometry/rigid3d.h"
#include "magist3r/official/registration.h"
#include "magist3r/util/check.h"
#include "magist3r/util/strings.h"

namespace magist3r::training {

namespace {

constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();

std::string Frames(const std::vector<int>& frames) {
  std::vector<std::string> parts;
  for (int f : frames) parts.push_back(std::to_string(f));
  return Join(parts, ",");
}

}  // namespace

MagmaRegime ParseMagmaRegime(const std::string& name, const std::string& what) {
  if (name == "multi-agent") return MagmaRegime::kMultiAgent;
  if (name == "single-agent") return MagmaRegime::kSingleAgent;
  ThrowError(what, ": unknown regime '", name, "' (known: multi-agent, single-agent)");
}

const char* MagmaRegimeName(MagmaRegime regime) {
  return regime == MagmaRegime::kMultiAgent ? "multi-agent" : "single-agent";
}

void MagmaSampleOptions::Check() const {
  MAGIST3R_REQUIRE(num_refs >= 1 && num_refs <= 64, "--refs must be in [1, 64], got ", num_refs);
  MAGIST3R_REQUIRE(num_new >= 1 && num_new <= 64, "--views must be in [1, 64], got ", num_new);
  MAGIST3R_REQUIRE(res >= 8 && res <= 4096, "sample resolution must be in [8, 4096], got ", res);
  MAGIST3R_REQUIRE(min_covisibility >= 0 && min_covisibility <= 1, "--min-covisibility must be in [0, 1], got ",
                   min_covisibility);
  MAGIST3R_REQUIRE(ref_keep_ratio > 0 && ref_keep_ratio <= 1, "ref_keep_ratio must be in (0, 1], got ",
                   ref_keep_ratio);
  MAGIST3R_REQUIRE(max_draws >= 1, "max_draws must be >= 1, got ", max_draws);
}

TrajectorySplit SplitTrajectory(int num_frames, MagmaRegime regime) {
  TrajectorySplit s;
  for (int f = 0; f < num_frames; f += 2) s.a.push_back(f);
  if (regime == MagmaRegime::kMultiAgent) {
    int last = num_frames - 1;
    if (last % 2 == 0) --last;
    for (int f = last; f >= 1; f -= 2) s.b.push_back(f);
  }
  return s;
}

SequenceGroundTruth::SequenceGroundTruth(const AgentSequence& seq, int res) : res_(res) {
  MAGIST3R_REQUIRE(seq.HasDepth(), "agent ", seq.name(), ": MAGMA training needs depth maps (", seq.FrameSource(0),
                   " has none)");
  MAGIST3R_REQUIRE(seq.HasGroundTruth(), "agent ", seq.name(), ": MAGMA training needs ground-truth poses");
  const PinholeCamera cam = seq.Camera();
  const int side = std::min(cam.width, cam.height), x0 = (cam.width - side) / 2, y0 = (cam.height - side) / 2;
  const double scale = static_cast<double>(res) / side;
  k_ << cam.fx * scale, 0, (cam.cx - x0) * scale, 0, cam.fy * scale, (cam.cy - y0) * scale, 0, 0, 1;
  const std::size_t px = static_cast<std::size_t>(res) * res;
  for (int f = 0; f < seq.NumFrames(); ++f) {
    const std::optional<Rigid3d> pose = seq.GroundTruthWorldFromCam(f);
    has_pose_.push_back(pose.has_value());
    if (!pose) {
      c2w_.push_back(Eigen::Matrix4d::Constant(kNaN));
      cam_.emplace_back(px, Eigen::Vector3f(kNaN, kNaN, kNaN));
      continue;
    }
    c2w_.push_back(pose->ToMatrix4());
    const DepthImage depth = seq.ReadDepth(f);
    MAGIST3R_REQUIRE(depth.width == cam.width && depth.height == cam.height, seq.FrameSource(f), ": depth map is ",
                     depth.width, "x", depth.height, ", the camera ", cam.width, "x", cam.height);
    std::vector<Eigen::Vector3f> pts(px);
    for (int y = 0; y < res; ++y) {
      for (int x = 0; x < res; ++x) {
        const int sx = x0 + std::min(side - 1, static_cast<int>(std::floor(x * static_cast<double>(side) / res)));
        const int sy = y0 + std::min(side - 1, static_cast<int>(std::floor(y * static_cast<double>(side) / res)));
        const float z = depth.at(sx, sy);
        pts[static_cast<std::size_t>(y) * res + x] =
            std::isfinite(z) && z > 0
                ? Eigen::Vector3f(static_cast<float>((sx - cam.cx) / cam.fx * z),
                                  static_cast<float>((sy - cam.cy) / cam.fy * z), z)
                : Eigen::Vector3f(kNaN, kNaN, kNaN);
      }
    }
    cam_.push_back(std::move(pts));
  }
  MAGIST3R_REQUIRE(std::find(has_pose_.begin(), has_pose_.end(), true) != has_pose_.end(), "agent ", seq.name(),
                   ": no frame has a ground-truth pose (", seq.FrameSource(0), ")");
}

double SequenceGroundTruth::Covisibility(int f, int c) const {
  const Eigen::Matrix4d c_from_f = c2w_[c].inverse() * c2w_[f];
  int seen = 0, total = 0;
  for (int y = 0; y < res_; y += 4) {
    for (int x = 0; x < res_; x += 4) {
      const Eigen::Vector3f& p = cam_[f][static_cast<std::size_t>(y) * res_ + x];
      if (!p.allFinite()) continue;
      ++total;
      const Eigen::Vector3d q = c_from_f.topLeftCorner<3, 3>() * p.cast<double>() + c_from_f.topRightCorner<3, 1>();
      if (q.z() <= 1e-6) continue;
      const long u = std::lround(k_(0, 0) * q.x() / q.z() + k_(0, 2));
      const long v = std::lround(k_(1, 1) * q.y() / q.z() + k_(1, 2));
      if (u < 0 || v < 0 || u >= res_ || v >= res_) continue;
      const float zc = cam_[c][static_cast<std::size_t>(v) * res_ + u].z();
      if (std::isfinite(zc) && std::abs(zc - q.z()) <= 0.05 * q.z()) ++seen;
    }
  }
  return total ? static_cast<double>(seen) / total : 0.0;
}

std::vector<MagmaTrainSample> MakeMagmaSamples(const AgentSequence& seq, const SequenceGroundTruth& gt,
                                               official::FeatureSource& source, const MagmaSampleOptions& o,
                                               int count, std::uint64_t seed,
                                               const std::function<void()>& progress) {
  o.Check();
  MAGIST3R_REQUIRE(gt.res() == o.res, "ground truth at ", gt.res(), " px for samples at ", o.res);
  MAGIST3R_REQUIRE(gt.num_frames() == seq.NumFrames(), "ground truth of ", gt.num_frames(), " frames for agent ",
                   seq.name(), " with ", seq.NumFrames());
  // The paper's split over the frames with a pose (all of them, unless the
  // dataset marks some unknown).
  std::vector<int> posed;
  for (int f = 0; f < seq.NumFrames(); ++f)
    if (gt.has_pose(f)) posed.push_back(f);
  TrajectorySplit split = SplitTrajectory(static_cast<int>(posed.size()), o.regime);
  for (std::vector<int>* part : {&split.a, &split.b})
    for (int& f : *part) f = posed[f];
  const std::vector<int>& reg = o.regime == MagmaRegime::kMultiAgent ? split.b : split.a;
  const int min_frames = o.regime == MagmaRegime::kMultiAgent ? std::max(o.num_refs, o.num_new) : o.num_refs + o.num_new;
  MAGIST3R_REQUIRE(static_cast<int>(reg.size()) >= o.num_new && static_cast<int>(split.a.size()) >= min_frames,
                   "agent ", seq.name(), ": ", posed.size(), " frames with a pose are too few for ", o.num_refs,
                   " references and ", o.num_new, " new views in the ", MagmaRegimeName(o.regime), " regime");
  std::mt19937_64 rng(seed);
  std::vector<MagmaTrainSample> out;
  for (int n = 0; n < count; ++n) {
    std::vector<int> window, refs;
    for (int draw = 0; draw < o.max_draws && refs.empty(); ++draw) {
      const int start = static_cast<int>(rng() % static_cast<std::uint64_t>(reg.size() - o.num_new + 1));
      window.assign(reg.begin() + start, reg.begin() + start + o.num_new);
      std::vector<std::pair<double, int>> scored;
      for (int c : split.a) {
        if (std::find(window.begin(), window.end(), c) != window.end()) continue;
        double s = 0;
        for (int f : window) s += gt.Covisibility(f, c);
        scored.emplace_back(s / window.size(), c);
      }
      std::stable_sort(scored.begin(), scored.end(), [](const auto& x, const auto& y) { return x.first > y.first; });
      if (scored.size() < static_cast<std::size_t>(o.num_refs) || scored[0].first < o.min_covisibility) continue;
      for (int k = 0; k < o.num_refs; ++k) refs.push_back(scored[k].second);
    }
    if (refs.empty()) break;

    const std::vector<official::FrameFeatures> rf = source.Predict(refs);
    const std::vector<official::FrameFeatures> nf = source.Predict(window);
    MAGIST3R_REQUIRE(rf.size() == refs.size() && nf.size() == window.size(), "feature source: wrong frame count");
    MagmaTrainSample s;
    s.num_refs = o.num_refs;
    s.num_new = o.num_new;
    s.res = o.res;
    s.origin = StrCat("agent ", seq.name(), " references ", Frames(refs), " new views ", Frames(window));
    official::MergeInput in;
    official::PrepareWindowMerge(rf, nf, o.ref_keep_ratio, o.depth_conf_thres, &in);
    s.ref_pts = std::move(in.ref_pts);
    s.src_pts = std::move(in.src_pts);
    s.vggt_tokens = std::move(in.vggt_tokens);
    s.pose_tokens = std::move(in.pose_tokens);
    s.salad_tokens = std::move(in.salad_tokens);
    // The backbones' pre-tail tokens (when kept): references, then new views.
    for (const std::vector<official::FrameFeatures>* group : {&rf, &nf})
      for (const official::FrameFeatures& f : *group) {
        s.vggt_pre_tail.insert(s.vggt_pre_tail.end(), f.vggt_pre_tail.begin(), f.vggt_pre_tail.end());
        s.salad_pre_tail.insert(s.salad_pre_tail.end(), f.salad_pre_tail.begin(), f.salad_pre_tail.end());
      }
    s.patch_h = rf[0].patch_h;
    s.patch_w = rf[0].patch_w;
    s.salad_grid_h = rf[0].salad_grid_h;
    s.salad_grid_w = rf[0].salad_grid_w;
    // Ground truth in the primary reference's camera frame.
    std::vector<int> views = refs;
    views.insert(views.end(), window.begin(), window.end());
    const Eigen::Matrix4d primary_inv = gt.c2w(refs[0]).inverse();
    for (int f : views) {
      const Eigen::Matrix4d c2g = primary_inv * gt.c2w(f);
      for (int r = 0; r < 4; ++r)
        for (int c = 0; c < 4; ++c) s.gt_c2w.push_back(static_cast<float>(c2g(r, c)));
      for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 3; ++c) s.gt_intrinsics.push_back(static_cast<float>(gt.intrinsics()(r, c)));
      for (const Eigen::Vector3f& p : gt.cam_points(f)) {
        const bool ok = p.allFinite();
        s.gt_valid.push_back(ok ? 1 : 0);
        const Eigen::Vector3d g = ok ? Eigen::Vector3d(c2g.topLeftCorner<3, 3>() * p.cast<double>() +
                                                       c2g.topRightCorner<3, 1>())
                                     : Eigen::Vector3d::Zero();
        for (int k = 0; k < 3; ++k) {
          s.gt_pts.push_back(static_cast<float>(g[k]));
          s.gt_cam_pts.push_back(ok ? p[k] : 0.0f);
        }
      }
    }
    out.push_back(std::move(s));
    if (progress) progress();
  }
  return out;
}

NewViewErrors MagmaNewViewErrors(const MagmaTrainSample& s, const std::vector<float>& pts3d) {
  const std::size_t px = static_cast<std::size_t>(s.res) * s.res;
  MAGIST3R_REQUIRE(pts3d.size() == s.num_views() * px * 3, s.origin, ": ", pts3d.size() / 3,
                   " predicted points for ", s.num_views(), " views of ", px);
  // Ratio of mean distances of the ground truth and the prediction, over all views.
  double sg = 0, sp = 0;
  std::size_t n = 0;
  for (std::size_t i = 0; i < s.gt_valid.size(); ++i) {
    if (!s.gt_valid[i]) continue;
    sg += Eigen::Vector3d(s.gt_pts[3 * i], s.gt_pts[3 * i + 1], s.gt_pts[3 * i + 2]).norm();
    sp += Eigen::Vector3d(pts3d[3 * i], pts3d[3 * i + 1], pts3d[3 * i + 2]).norm();
    ++n;
  }
  const double k = sp > 0 ? sg / sp : 1.0, zh = n ? sg / n : 1.0;
  NewViewErrors e;
  for (int j = 0; j < s.num_new; ++j) {
    const std::size_t v = s.num_refs + j;
    std::vector<Eigen::Vector3d> src, dst;
    for (std::size_t i = 0; i < px; ++i) {
      const float* c = &s.src_pts[(j * px + i) * 3];
      if (c[0] == 0.0f && c[1] == 0.0f && c[2] == 0.0f) continue;  // masked
      const float* p = &pts3d[(v * px + i) * 3];
      src.emplace_back(c[0], c[1], c[2]);
      dst.emplace_back(k * p[0], k * p[1], k * p[2]);
    }
    if (src.size() < 3) continue;
    const Sim3d est = official::WeightedUmeyama(src, dst, std::vector<double>(src.size(), 1.0));
    Eigen::Matrix3d R;
    Eigen::Vector3d t;
    for (int r = 0; r < 3; ++r) {
      for (int c = 0; c < 3; ++c) R(r, c) = s.gt_c2w[v * 16 + r * 4 + c];
      t[r] = s.gt_c2w[v * 16 + r * 4 + 3];
    }
    e.rotation_deg.push_back(RotationAngle(est.rotation, Eigen::Quaterniond(R)) * 180.0 / M_PI);
    e.centre_rel.push_back((est.translation - t).norm() / zh);
  }
  return e;
}

}  // namespace magist3r::training
