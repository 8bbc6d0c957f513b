#include "magist3r/synthetic/renderer.h"

#include <embree3/rtcore.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>

#include "magist3r/synthetic/random.h"
#include "magist3r/synthetic/texture.h"
#include "magist3r/util/check.h"
#include "magist3r/util/logging.h"
#include "magist3r/util/thread_pool.h"

namespace magist3r::synthetic {

using Eigen::Vector3d;
using Eigen::Vector3f;

void RenderOptions::Check() const {
  MAGIST3R_REQUIRE(supersample == 1 || supersample == 2,
                   "render supersample: expected 1 or 2, got ", supersample);
  MAGIST3R_REQUIRE(ambient >= 0 && ambient <= 1, "render ambient: expected 0 to 1, got ", ambient);
  MAGIST3R_REQUIRE(specular_exponent >= 1, "render specular_exponent: expected >= 1, got ",
                   specular_exponent);
  MAGIST3R_REQUIRE(max_depth > 0 && max_depth <= 10.0,
                   "render max_depth: expected (0, 10] m (16-bit PNG at 6553.5/m), got ", max_depth);
  MAGIST3R_REQUIRE(gamma > 0, "render gamma: expected > 0, got ", gamma);
}

void DepthNoiseOptions::Check() const {
  MAGIST3R_REQUIRE(base_sigma >= 0 && quadratic >= 0, "depth noise: sigmas must be >= 0");
  MAGIST3R_REQUIRE(grazing_angle_deg > 0 && grazing_angle_deg <= 90,
                   "depth noise grazing_angle_deg: expected (0, 90], got ", grazing_angle_deg);
  MAGIST3R_REQUIRE(dropout >= 0 && dropout < 1, "depth noise dropout: expected [0, 1), got ",
                   dropout);
}

namespace {
constexpr unsigned kMaskWorld = 1;
constexpr unsigned kMaskOverhead = 2;

void EmbreeError(void*, RTCError code, const char* message) {
  MAGIST3R_LOG(ERROR) << "Embree error " << static_cast<int>(code) << ": "
                      << (message ? message : "");
}
}  // namespace

struct Renderer::Impl {
  RTCDevice device = nullptr;
  RTCScene rtc_scene = nullptr;
  // Scene triangle index of each primitive of geometry 0 (world) and 1 (overhead).
  std::array<std::vector<int>, 2> prim_to_triangle;
  std::vector<Vector3f> normals;  // unit normal per scene triangle

  ~Impl() {
    if (rtc_scene) rtcReleaseScene(rtc_scene);
    if (device) rtcReleaseDevice(device);
  }
};

Renderer::Renderer(const Scene& scene) : scene_(scene), impl_(std::make_unique<Impl>()) {
  const TriangleMesh& mesh = scene.mesh;
  MAGIST3R_CHECK(mesh.triangle_material.size() == mesh.triangles.size());
  MAGIST3R_CHECK(mesh.triangle_region.size() == mesh.triangles.size());
  MAGIST3R_CHECK(mesh.triangle_overhead.size() == mesh.triangles.size());
  // One build thread: the BVH (and so tie-breaking between coplanar hits) is
  // the same on every run.
  impl_->device = rtcNewDevice("threads=1");
  MAGIST3R_CHECK(impl_->device != nullptr, "rtcNewDevice failed: ",
                 static_cast<int>(rtcGetDeviceError(nullptr)));
  rtcSetDeviceErrorFunction(impl_->device, EmbreeError, nullptr);
  impl_->rtc_scene = rtcNewScene(impl_->device);
  rtcSetSceneFlags(impl_->rtc_scene, RTC_SCENE_FLAG_ROBUST);
  rtcSetSceneBuildQuality(impl_->rtc_scene, RTC_BUILD_QUALITY_HIGH);

  impl_->normals.resize(mesh.triangles.size());
  for (std::size_t i = 0; i < mesh.triangles.size(); ++i) {
    const auto& t = mesh.triangles[i];
    const Vector3f n = (mesh.vertices[t[1]] - mesh.vertices[t[0]])
                           .cross(mesh.vertices[t[2]] - mesh.vertices[t[0]]);
    impl_->normals[i] = n.norm() > 0 ? n.normalized() : Vector3f::UnitZ();
    impl_->prim_to_triangle[mesh.triangle_overhead[i] ? 1 : 0].push_back(static_cast<int>(i));
  }
  for (unsigned g = 0; g < 2; ++g) {
    const auto& prims = impl_->prim_to_triangle[g];
    if (prims.empty()) continue;
    RTCGeometry geom = rtcNewGeometry(impl_->device, RTC_GEOMETRY_TYPE_TRIANGLE);
    auto* vb = static_cast<float*>(rtcSetNewGeometryBuffer(
        geom, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3, 3 * sizeof(float), mesh.vertices.size()));
    for (std::size_t v = 0; v < mesh.vertices.size(); ++v)
      for (int k = 0; k < 3; ++k) vb[3 * v + k] = mesh.vertices[v][k];
    auto* ib = static_cast<unsigned*>(rtcSetNewGeometryBuffer(
        geom, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3, 3 * sizeof(unsigned), prims.size()));
    for (std::size_t p = 0; p < prims.size(); ++p)
      for (int k = 0; k < 3; ++k) ib[3 * p + k] = static_cast<unsigned>(mesh.triangles[prims[p]][k]);
    rtcSetGeometryMask(geom, g == 0 ? kMaskWorld : kMaskOverhead);
    rtcCommitGeometry(geom);
    rtcAttachGeometryByID(impl_->rtc_scene, geom, g);
    rtcReleaseGeometry(geom);
  }
  rtcCommitScene(impl_->rtc_scene);
}

Renderer::~Renderer() = default;

bool Renderer::Intersect(const Vector3f& origin, const Vector3f& direction, RayHit* hit,
                         float t_min, float t_max, bool with_overhead) const {
  RTCIntersectContext context;
  rtcInitIntersectContext(&context);
  RTCRayHit rh;
  rh.ray.org_x = origin.x();
  rh.ray.org_y = origin.y();
  rh.ray.org_z = origin.z();
  rh.ray.dir_x = direction.x();
  rh.ray.dir_y = direction.y();
  rh.ray.dir_z = direction.z();
  rh.ray.tnear = t_min;
  rh.ray.tfar = t_max;
  rh.ray.time = 0;
  rh.ray.mask = with_overhead ? (kMaskWorld | kMaskOverhead) : kMaskWorld;
  rh.ray.id = 0;
  rh.ray.flags = 0;
  rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
  rh.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
  rtcIntersect1(impl_->rtc_scene, &context, &rh);
  if (rh.hit.geomID == RTC_INVALID_GEOMETRY_ID) return false;
  hit->t = rh.ray.tfar;
  hit->triangle = impl_->prim_to_triangle[rh.hit.geomID][rh.hit.primID];
  Vector3f n = impl_->normals[hit->triangle];
  if (n.dot(direction) > 0) n = -n;
  hit->normal = n;
  return true;
}

namespace {

bool Occluded(RTCScene scene, const Vector3f& origin, const Vector3f& direction, float t_max) {
  RTCIntersectContext context;
  rtcInitIntersectContext(&context);
  RTCRay ray;
  ray.org_x = origin.x();
  ray.org_y = origin.y();
  ray.org_z = origin.z();
  ray.dir_x = direction.x();
  ray.dir_y = direction.y();
  ray.dir_z = direction.z();
  ray.tnear = 0;
  ray.tfar = t_max;
  ray.time = 0;
  ray.mask = kMaskWorld | kMaskOverhead;
  ray.id = 0;
  ray.flags = 0;
  rtcOccluded1(scene, &context, &ray);
  return ray.tfar < 0;  // Embree sets tfar = -inf on a hit
}

}  // namespace

RenderResult Renderer::Render(const PinholeCamera& camera, const Rigid3d& world_from_cam,
                              const RenderOptions& options, double exposure) const {
  options.Check();
  camera.Check("render camera");
  const int w = camera.width, h = camera.height;
  RenderResult out;
  out.rgb = RgbImage(w, h, 3, 0);
  out.depth = DepthImage(w, h, 1, 0.0f);
  out.incidence = Image<float>(w, h, 1, 0.0f);
  out.triangle = Image<std::int32_t>(w, h, 1, -1);
  const Eigen::Matrix3f R = world_from_cam.RotationMatrix().cast<float>();
  const Vector3f centre = world_from_cam.translation.cast<float>();
  const float ambient = static_cast<float>(options.ambient);
  const float spec_exp = static_cast<float>(options.specular_exponent);
  const float max_depth = static_cast<float>(options.max_depth);
  const float exp_f = static_cast<float>(exposure);

  // Radiance along one ray whose hit is known.
  auto shade = [&](const Vector3f& dir, const RayHit& hit) -> Vector3f {
    const Vector3f p = centre + hit.t * dir;
    const Material& mat = scene_.materials[scene_.mesh.triangle_material[hit.triangle]];
    const Region& region = scene_.regions[scene_.mesh.triangle_region[hit.triangle]];
    const Vector3f& n = hit.normal;
    const Vector3f albedo = EvaluateAlbedo(mat, p, n);
    Vector3f radiance = ambient * albedo;
    const Vector3f view = -dir.normalized();
    const Vector3f origin = p + 1e-3f * n;
    for (const PointLight& light : region.lights) {
      Vector3f l = light.position.cast<float>() - p;
      const float d2 = l.squaredNorm();
      const float d = std::sqrt(d2);
      l /= d;
      const float ndl = n.dot(l);
      if (ndl <= 0) continue;
      if (options.shadows && Occluded(impl_->rtc_scene, origin, l, d - 2e-3f)) continue;
      const Vector3f e = light.intensity.cast<float>() * (ndl / d2);
      radiance += albedo.cwiseProduct(e);
      if (mat.specular > 0) {
        const Vector3f half = (l + view).normalized();
        const float s = std::pow(std::max(0.0f, n.dot(half)), spec_exp);
        radiance += mat.specular * s * e;
      }
    }
    return radiance;
  };
  // Tone curve as a table over 4096 linear levels.
  constexpr int kLevels = 4096;
  std::array<std::uint8_t, kLevels + 1> curve;
  for (int i = 0; i <= kLevels; ++i)
    curve[i] = static_cast<std::uint8_t>(
        std::lround(std::pow(static_cast<double>(i) / kLevels, 1.0 / options.gamma) * 255.0));
  auto to_byte = [&](float v) -> std::uint8_t {
    const float x = std::clamp(v * exp_f, 0.0f, 1.0f) * kLevels;
    return curve[static_cast<int>(x + 0.5f)];
  };
  const float fx = static_cast<float>(camera.fx), fy = static_cast<float>(camera.fy);
  const float cx = static_cast<float>(camera.cx), cy = static_cast<float>(camera.cy);
  auto ray_dir = [&](float u, float v) -> Vector3f {
    return R * Vector3f((u - cx) / fx, (v - cy) / fy, 1.0f);
  };

  ParallelFor(
      0, static_cast<std::size_t>(h),
      [&](std::size_t row) {
        const int v = static_cast<int>(row);
        std::uint8_t* rgb = out.rgb.row(v);
        for (int u = 0; u < w; ++u) {
          const Vector3f dir = ray_dir(static_cast<float>(u), static_cast<float>(v));
          RayHit hit;
          const bool has_hit = Intersect(centre, dir, &hit);
          if (has_hit) {
            out.depth.at(u, v) = hit.t <= max_depth ? hit.t : 0.0f;
            out.incidence.at(u, v) = std::abs(hit.normal.dot(dir)) / dir.norm();
            out.triangle.at(u, v) = hit.triangle;
          }
          Vector3f radiance = Vector3f::Zero();
          if (options.supersample == 1) {
            if (has_hit) radiance = shade(dir, hit);
          } else {
            for (int s = 0; s < 4; ++s) {
              const float du = (s & 1) ? 0.25f : -0.25f, dv = (s & 2) ? 0.25f : -0.25f;
              const Vector3f sdir = ray_dir(u + du, v + dv);
              RayHit shit;
              if (Intersect(centre, sdir, &shit)) radiance += 0.25f * shade(sdir, shit);
            }
          }
          for (int k = 0; k < 3; ++k) rgb[3 * u + k] = to_byte(radiance[k]);
        }
      },
      options.num_threads);
  return out;
}

Renderer::TopDownMap Renderer::RenderTopDown(double ppm, double margin_m, int num_threads) const {
  MAGIST3R_REQUIRE(ppm > 0, "top-down map: pixels_per_metre must be positive, got ", ppm);
  Eigen::AlignedBox2d b;
  for (const Region& r : scene_.regions) b.extend(r.box);
  b.extend(b.min() - Eigen::Vector2d::Constant(margin_m));
  b.extend(b.max() + Eigen::Vector2d::Constant(margin_m));
  TopDownMap map;
  map.x0 = b.min().x();
  map.y1 = b.max().y();
  map.pixels_per_metre = ppm;
  const int w = static_cast<int>(std::ceil(b.sizes().x() * ppm));
  const int h = static_cast<int>(std::ceil(b.sizes().y() * ppm));
  map.image = RgbImage(w, h, 3, 40);
  const float top = static_cast<float>(scene_.Bounds().max().z() + 1.0);
  ParallelFor(
      0, static_cast<std::size_t>(h),
      [&](std::size_t row) {
        for (int u = 0; u < w; ++u) {
          const Vector3f o(static_cast<float>(map.x0 + (u + 0.5) / ppm),
                           static_cast<float>(map.y1 - (row + 0.5) / ppm), top);
          RayHit hit;
          if (!Intersect(o, Vector3f(0, 0, -1), &hit, 0.0f, 1e30f, false)) continue;
          const Vector3f p = o + hit.t * Vector3f(0, 0, -1);
          const Material& mat = scene_.materials[scene_.mesh.triangle_material[hit.triangle]];
          Vector3f c = EvaluateAlbedo(mat, p, hit.normal);
          // Darken with distance below the highest furniture: floor darker than tables.
          c *= 0.7f + 0.3f * std::clamp(p.z() / 1.5f, 0.0f, 1.0f);
          for (int k = 0; k < 3; ++k)
            map.image.at(u, static_cast<int>(row), k) = static_cast<std::uint8_t>(
                std::lround(std::pow(std::clamp(c[k], 0.0f, 1.0f), 1.0f / 2.2f) * 255.0f));
        }
      },
      num_threads);
  return map;
}

DepthImage ApplyDepthNoise(const DepthImage& depth, const Image<float>& incidence,
                           const DepthNoiseOptions& options, std::uint64_t seed) {
  options.Check();
  MAGIST3R_CHECK(depth.width == incidence.width && depth.height == incidence.height);
  DepthImage out = depth;
  const float min_cos = static_cast<float>(std::cos(options.grazing_angle_deg * M_PI / 180.0));
  for (std::size_t i = 0; i < out.data.size(); ++i) {
    const float z = depth.data[i];
    if (!(z > 0)) continue;
    const std::uint64_t h = HashCombine(seed, i);
    const double u1 = 1.0 - HashToUnit(h);
    const double u2 = HashToUnit(Mix64(h));
    const double u3 = HashToUnit(Mix64(h ^ 0x51afd7ed558ccd));
    if (incidence.data[i] < min_cos || u3 < options.dropout) {
      out.data[i] = 0.0f;
      continue;
    }
    const double g = std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * M_PI * u2);
    const double dz = z - options.z0;
    const double sigma = options.base_sigma + options.quadratic * dz * dz;
    out.data[i] = static_cast<float>(std::max(0.01, z + sigma * g));
  }
  return out;
}

}  // namespace magist3r::synthetic
