#include "magist3r/synthetic/covisibility.h"

#include <algorithm>
#include <cmath>

#include "magist3r/util/check.h"

namespace magist3r::synthetic {

using Eigen::Vector3d;

void CovisibilityOptions::Check() const {
  MAGIST3R_REQUIRE(frame_stride >= 1 && frame_stride <= 1000,
                   "covisibility.frame_stride: expected 1 to 1000, got ", frame_stride);
  MAGIST3R_REQUIRE(grid_width >= 4 && grid_width <= 512,
                   "covisibility.grid_width: expected 4 to 512, got ", grid_width);
  MAGIST3R_REQUIRE(sample_step >= 1 && sample_step <= grid_width / 2,
                   "covisibility.sample_step: expected 1 to grid_width / 2, got ", sample_step);
  MAGIST3R_REQUIRE(min_overlap > 0 && min_overlap <= 1,
                   "covisibility.min_overlap: expected (0, 1], got ", min_overlap);
  MAGIST3R_REQUIRE(depth_tolerance >= 0 && depth_tolerance <= 1,
                   "covisibility.depth_tolerance: expected 0 to 1, got ", depth_tolerance);
  MAGIST3R_REQUIRE(max_depth > 0.5 && max_depth <= 1000,
                   "covisibility.max_depth: expected (0.5, 1000] m, got ", max_depth);
  MAGIST3R_REQUIRE(max_view_angle_deg > 0 && max_view_angle_deg <= 180,
                   "covisibility.max_view_angle_deg: expected (0, 180], got ", max_view_angle_deg);
  MAGIST3R_REQUIRE(max_scale_ratio >= 1, "covisibility.max_scale_ratio: expected >= 1, got ",
                   max_scale_ratio);
}

namespace {

constexpr double kNear = 0.05;     // metres in front of the camera
constexpr double kDepthSlack = 0.02;  // metres

// One measured frame: its coarse depth, its samples and their bounding sphere.
struct View {
  Eigen::Matrix3d cam_from_world;
  Vector3d cam_t;  // cam_from_world translation
  Vector3d center_cam;  // the camera centre (world)
  std::vector<float> depth;  // grid_w * grid_h, 0 = nothing within max_depth
  std::vector<Vector3d> samples;  // world points
  std::vector<Vector3d> normals;  // their surface normals, towards this camera
  Vector3d center = Vector3d::Zero();
  double radius = 0;
};

// Frustum side planes (unit normals in camera coordinates; inside: n . p >= 0).
struct Frustum {
  Vector3d planes[4];
};

Frustum MakeFrustum(const PinholeCamera& c) {
  const double left = (-0.5 - c.cx) / c.fx, right = (c.width - 0.5 - c.cx) / c.fx;
  const double top = (-0.5 - c.cy) / c.fy, bottom = (c.height - 0.5 - c.cy) / c.fy;
  Frustum f;
  f.planes[0] = Vector3d(1, 0, -left).normalized();    // x >= left * z
  f.planes[1] = Vector3d(-1, 0, right).normalized();   // x <= right * z
  f.planes[2] = Vector3d(0, 1, -top).normalized();     // y >= top * z
  f.planes[3] = Vector3d(0, -1, bottom).normalized();  // y <= bottom * z
  return f;
}

// Whether the sphere of `a`'s samples may reach into `b`'s frustum.
bool MayReach(const View& a, const View& b, const Frustum& frustum) {
  const Vector3d c = b.cam_from_world * a.center + b.cam_t;
  if (c.z() + a.radius < kNear) return false;
  for (const Vector3d& n : frustum.planes)
    if (n.dot(c) < -a.radius) return false;
  return true;
}

// Whether the share of a's samples that b sees is at least `need` samples.
bool SeesEnough(const View& a, const View& b, const PinholeCamera& cam, int need,
                const CovisibilityOptions& o) {
  const int n = static_cast<int>(a.samples.size());
  const int allowed_misses = n - need;
  int seen = 0, missed = 0;
  const Vector3d b_center = b.center_cam;
  const double cos_max_angle = std::cos(o.max_view_angle_deg * M_PI / 180.0);
  for (std::size_t i = 0; i < a.samples.size(); ++i) {
    const Vector3d& p = a.samples[i];
    const Vector3d q = b.cam_from_world * p + b.cam_t;
    bool visible = false;
    // b must be on the side of the surface that a saw (not behind a thin wall).
    // ... and from a similar viewpoint: rays from a and b to p at most
    // max_view_angle_deg apart, distances at most max_scale_ratio apart.
    const Vector3d from_a = a.center_cam - p, from_b = b_center - p;
    const double da = from_a.norm(), db = from_b.norm();
    const bool similar = db <= o.max_scale_ratio * da && da <= o.max_scale_ratio * db &&
                         from_a.dot(from_b) >= cos_max_angle * da * db;
    if (q.z() >= kNear && similar && a.normals[i].dot(from_b) > 0) {
      const double u = cam.fx * q.x() / q.z() + cam.cx, v = cam.fy * q.y() / q.z() + cam.cy;
      if (u >= -0.5 && v >= -0.5 && u < cam.width - 0.5 && v < cam.height - 0.5) {
        const int u0 = std::clamp(static_cast<int>(std::floor(u)), 0, cam.width - 1);
        const int v0 = std::clamp(static_cast<int>(std::floor(v)), 0, cam.height - 1);
        const int u1 = std::min(u0 + 1, cam.width - 1), v1 = std::min(v0 + 1, cam.height - 1);
        float d = 0;
        bool nothing = false;  // some neighbouring ray saw nothing within max_depth
        for (const int idx : {v0 * cam.width + u0, v0 * cam.width + u1, v1 * cam.width + u0,
                              v1 * cam.width + u1}) {
          const float di = b.depth[idx];
          if (di > 0) d = std::max(d, di);
          else nothing = true;
        }
        const double limit = nothing ? o.max_depth : static_cast<double>(d);
        visible = q.z() <= limit * (1 + o.depth_tolerance) + kDepthSlack;
      }
    }
    if (visible) {
      if (++seen >= need) return true;
    } else if (++missed > allowed_misses) {
      return false;
    }
  }
  return seen >= need;
}

// The dataset camera scaled down to the coarse grid (grid_width columns, the
// same field of view and aspect ratio).
PinholeCamera GridCamera(const PinholeCamera& camera, const CovisibilityOptions& o) {
  const int gw = o.grid_width;
  const int gh = std::max(2, static_cast<int>(std::lround(1.0 * gw * camera.height / camera.width)));
  return camera.Scaled(gw, gh);
}

// The measured views (every frame_stride-th frame) of every agent on the
// coarse grid camera `cam`.
std::vector<std::vector<View>> MeasureViews(const Renderer& renderer, const PinholeCamera& cam,
                                            const std::vector<std::vector<Rigid3d>>& poses,
                                            const CovisibilityOptions& o) {
  const int n = static_cast<int>(poses.size());
  const int gw = cam.width, gh = cam.height;
  std::vector<std::vector<View>> views(n);
  for (int a = 0; a < n; ++a) {
    for (std::size_t f = 0; f < poses[a].size(); f += o.frame_stride) {
      View v;
      const Eigen::Matrix3d R = poses[a][f].RotationMatrix();
      const Vector3d t = poses[a][f].translation;
      v.cam_from_world = R.transpose();
      v.cam_t = -(R.transpose() * t);
      v.center_cam = t;
      v.depth.assign(static_cast<std::size_t>(gw) * gh, 0.0f);
      const int half = o.sample_step / 2;
      for (int y = 0; y < gh; ++y)
        for (int x = 0; x < gw; ++x) {
          const Vector3d dir = R * cam.Ray(Eigen::Vector2d(x, y));
          RayHit hit;
          if (!renderer.Intersect(t.cast<float>(), dir.cast<float>(), &hit, 1e-3f,
                                  static_cast<float>(o.max_depth)))
            continue;
          v.depth[y * gw + x] = hit.t;  // the ray has unit z: t is the z-depth
          if (x % o.sample_step == half && y % o.sample_step == half) {
            v.samples.push_back(t + static_cast<double>(hit.t) * dir);
            v.normals.push_back(hit.normal.cast<double>());
          }
        }
      if (!v.samples.empty()) {
        for (const Vector3d& p : v.samples) v.center += p;
        v.center /= static_cast<double>(v.samples.size());
        for (const Vector3d& p : v.samples) v.radius = std::max(v.radius, (p - v.center).norm());
      }
      views[a].push_back(std::move(v));
    }
  }
  return views;
}

}  // namespace

void FinishCovisibilityGraph(CovisibilityReport* r) {
  const int n = r->num_agents;
  r->edges.clear();
  for (int i = 0; i < n; ++i)
    for (int j = i + 1; j < n; ++j)
      if (r->pairs[i][j] > 0) r->edges.emplace_back(i, j);
  r->component.assign(n, -1);
  int next = 0;
  for (int s = 0; s < n; ++s) {
    if (r->component[s] >= 0) continue;
    std::vector<int> stack{s};
    r->component[s] = next;
    while (!stack.empty()) {
      const int i = stack.back();
      stack.pop_back();
      for (int j = 0; j < n; ++j)
        if (j != i && r->pairs[i][j] > 0 && r->component[j] < 0) {
          r->component[j] = next;
          stack.push_back(j);
        }
    }
    ++next;
  }
  r->connected = next <= 1;
  r->linked_to_first.clear();
  for (int i = 0; i < n; ++i)
    if (r->component[i] == 0) r->linked_to_first.push_back(i);
}

CovisibilityReport ComputeCovisibility(const Renderer& renderer, const PinholeCamera& camera,
                                       const std::vector<std::vector<Rigid3d>>& poses,
                                       const CovisibilityOptions& o) {
  o.Check();
  camera.Check("covisibility camera");
  const PinholeCamera cam = GridCamera(camera, o);
  const Frustum frustum = MakeFrustum(cam);
  const int n = static_cast<int>(poses.size());
  const std::vector<std::vector<View>> views = MeasureViews(renderer, cam, poses, o);

  CovisibilityReport r;
  r.num_agents = n;
  r.frame_stride = o.frame_stride;
  r.pairs.assign(n, std::vector<long long>(n, 0));
  r.pair_share.assign(n, std::vector<double>(n, 0.0));
  r.share.assign(n, 0.0);
  r.frame_covisible.resize(n);
  for (int a = 0; a < n; ++a) {
    r.frames.push_back(static_cast<int>(views[a].size()));
    r.frame_covisible[a].assign(views[a].size(), 0);
  }
  auto need = [&](const View& v) {
    return std::max(1, static_cast<int>(std::ceil(o.min_overlap * v.samples.size() - 1e-9)));
  };
  for (int i = 0; i < n; ++i) {
    for (int j = i + 1; j < n; ++j) {
      std::vector<char> hit_i(views[i].size(), 0), hit_j(views[j].size(), 0);
      long long count = 0;
      for (std::size_t k = 0; k < views[i].size(); ++k) {
        const View& a = views[i][k];
        if (a.samples.empty()) continue;
        for (std::size_t l = 0; l < views[j].size(); ++l) {
          const View& b = views[j][l];
          if (b.samples.empty() || !MayReach(a, b, frustum) || !MayReach(b, a, frustum)) continue;
          if (!SeesEnough(a, b, cam, need(a), o) || !SeesEnough(b, a, cam, need(b), o)) continue;
          ++count;
          hit_i[k] = 1;
          hit_j[l] = 1;
        }
      }
      r.pairs[i][j] = r.pairs[j][i] = count;
      auto share = [](const std::vector<char>& h) {
        return h.empty() ? 0.0
                         : static_cast<double>(std::count(h.begin(), h.end(), 1)) / h.size();
      };
      r.pair_share[i][j] = share(hit_i);
      r.pair_share[j][i] = share(hit_j);
      for (std::size_t k = 0; k < hit_i.size(); ++k) r.frame_covisible[i][k] |= hit_i[k];
      for (std::size_t l = 0; l < hit_j.size(); ++l) r.frame_covisible[j][l] |= hit_j[l];
    }
  }
  for (int a = 0; a < n; ++a) {
    const auto& h = r.frame_covisible[a];
    r.share[a] = h.empty() ? 0.0 : static_cast<double>(std::count(h.begin(), h.end(), 1)) / h.size();
  }
  FinishCovisibilityGraph(&r);
  return r;
}

void LookAlikeOptions::Check() const {
  MAGIST3R_REQUIRE(tolerance > 0 && tolerance < 1, "look_alike.tolerance: expected (0, 1), got ", tolerance);
  MAGIST3R_REQUIRE(min_view_share > 0 && min_view_share <= 1, "look_alike.min_view_share: expected (0, 1], got ",
                   min_view_share);
  MAGIST3R_REQUIRE(min_view_samples >= 1, "look_alike.min_view_samples: expected >= 1, got ", min_view_samples);
}

namespace {

// Samples of `from` (world points, moved by `shift`) against the views of
// `to`: per view of `to`, the samples that agree with its depth and those in
// its free space.
void Contrast(const std::vector<View>& from, const std::vector<View>& to, const Vector3d& shift,
              const PinholeCamera& cam, const Frustum& frustum, double max_depth, double tolerance,
              std::vector<long long>* agree, std::vector<long long>* contradict) {
  agree->assign(to.size(), 0);
  contradict->assign(to.size(), 0);
  for (std::size_t l = 0; l < to.size(); ++l) {
    const View& b = to[l];
    for (const View& a0 : from) {
      if (a0.samples.empty()) continue;
      View moved_sphere;  // only centre and radius matter for MayReach
      moved_sphere.center = a0.center + shift;
      moved_sphere.radius = a0.radius;
      if (!MayReach(moved_sphere, b, frustum)) continue;
      for (const Vector3d& p0 : a0.samples) {
        const Vector3d q = b.cam_from_world * (p0 + shift) + b.cam_t;
        if (q.z() < kNear) continue;
        const double u = cam.fx * q.x() / q.z() + cam.cx, v = cam.fy * q.y() / q.z() + cam.cy;
        if (!(u >= -0.5 && v >= -0.5 && u < cam.width - 0.5 && v < cam.height - 0.5)) continue;
        const int x = std::clamp(static_cast<int>(std::lround(u)), 0, cam.width - 1);
        const int y = std::clamp(static_cast<int>(std::lround(v)), 0, cam.height - 1);
        const float d = b.depth[y * cam.width + x];
        const double seen = d > 0 ? static_cast<double>(d) : max_depth;
        if (q.z() < seen * (1 - tolerance)) ++(*contradict)[l];
        else if (q.z() <= seen * (1 + tolerance)) ++(*agree)[l];
      }
    }
  }
}

}  // namespace

std::vector<LookAlikeContrast> ComputeLookAlikeContrast(const Renderer& renderer, const PinholeCamera& camera,
                                                        const std::vector<std::vector<Rigid3d>>& poses,
                                                        const std::vector<Eigen::Vector3d>& offsets,
                                                        const CovisibilityOptions& o, const LookAlikeOptions& la) {
  o.Check();
  la.Check();
  std::vector<LookAlikeContrast> out;
  if (offsets.empty()) return out;
  const PinholeCamera cam = GridCamera(camera, o);
  const Frustum frustum = MakeFrustum(cam);
  const std::vector<std::vector<View>> views = MeasureViews(renderer, cam, poses, o);
  const int n = static_cast<int>(poses.size());
  for (int i = 0; i < n; ++i)
    for (int j = i + 1; j < n; ++j) {
      LookAlikeContrast best;
      bool have = false;
      for (const Vector3d& offset : offsets)
        for (const double sign : {1.0, -1.0}) {
          LookAlikeContrast c;
          c.agent_i = i;
          c.agent_j = j;
          c.shift = sign * offset;
          // j's samples moved onto i's views, and i's moved back onto j's.
          std::vector<long long> a1, c1, a2, c2;
          Contrast(views[j], views[i], c.shift, cam, frustum, o.max_depth, la.tolerance, &a1, &c1);
          Contrast(views[i], views[j], -c.shift, cam, frustum, o.max_depth, la.tolerance, &a2, &c2);
          a1.insert(a1.end(), a2.begin(), a2.end());
          c1.insert(c1.end(), c2.begin(), c2.end());
          for (std::size_t k = 0; k < a1.size(); ++k) {
            c.agree += a1[k];
            c.contradict += c1[k];
            const long long comparable = a1[k] + c1[k];
            if (comparable >= la.min_view_samples)
              c.worst_view = std::max(c.worst_view, static_cast<double>(c1[k]) / comparable);
          }
          const long long total = c.agree + c.contradict;
          c.contradiction = total > 0 ? static_cast<double>(c.contradict) / total : 0.0;
          c.distinguishable = c.worst_view >= la.min_view_share;
          if (!have || c.agree > best.agree) best = c;
          have = true;
        }
      out.push_back(best);
    }
  return out;
}

}  // namespace magist3r::synthetic
