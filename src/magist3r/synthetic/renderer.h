// Ray-cast renderer of a synthetic Scene (Embree 3): RGB with Lambertian
// shading plus a faint specular highlight from the region's point lights
// (optionally with shadows) and ambient light, and metric z-depth along the
// optical axis. Threads over image rows. Thread-safe after construction.
#pragma once

#include <cstdint>
#include <memory>

#include <Eigen/Core>

#include "magist3r/geometry/camera.h"
#include "magist3r/geometry/rigid3d.h"
#include "magist3r/io/image.h"
#include "magist3r/synthetic/scene.h"

namespace magist3r::synthetic {

struct RenderOptions {
  // Colour rays per pixel along each axis: 1 (one ray through the pixel
  // centre) or 2 (2x2 supersampling for antialiasing). Depth always comes from
  // the pixel centre.
  int supersample = 1;
  // Cast shadow rays towards the lights.
  bool shadows = true;
  // Ambient light (fraction of the albedo seen everywhere).
  double ambient = 0.22;
  // Exponent of the Blinn-Phong highlight of specular materials.
  double specular_exponent = 40.0;
  // Depth beyond this (metres) is stored as invalid (0), like a sensor's range.
  double max_depth = 10.0;
  // Output gamma (linear radiance^(1/gamma)).
  double gamma = 2.2;
  // Threads over image rows (<= 0: all cores).
  int num_threads = 0;

  void Check() const;  // throws magist3r::Error naming the bad field
};

struct RenderResult {
  RgbImage rgb;
  // Noise-free z-depth in metres; 0 where the ray hit nothing or beyond max_depth.
  DepthImage depth;
  // |cos| of the angle between the viewing ray and the surface normal (0 where
  // nothing was hit); used to drop depth at grazing angles.
  Image<float> incidence;
  // The hit triangle per pixel, -1 for none.
  Image<std::int32_t> triangle;
};

struct RayHit {
  float t = 0;           // distance in units of |direction|
  int triangle = -1;     // index into scene.mesh.triangles
  Eigen::Vector3f normal = Eigen::Vector3f::Zero();  // unit, facing the ray origin
};

class Renderer {
 public:
  // Builds the acceleration structure. Keeps a reference to `scene`, which
  // must outlive the renderer.
  explicit Renderer(const Scene& scene);
  ~Renderer();
  Renderer(const Renderer&) = delete;
  Renderer& operator=(const Renderer&) = delete;

  // Renders the view of a camera at `world_from_cam` (OpenCV camera axes).
  // `exposure` scales the radiance before tone mapping (1 = nominal).
  RenderResult Render(const PinholeCamera& camera, const Rigid3d& world_from_cam,
                      const RenderOptions& options = {}, double exposure = 1.0) const;

  // The nearest hit along origin + t * direction for t in (t_min, t_max).
  // `with_overhead=false` ignores ceilings and lamps.
  bool Intersect(const Eigen::Vector3f& origin, const Eigen::Vector3f& direction, RayHit* hit,
                 float t_min = 0.0f, float t_max = 1e30f, bool with_overhead = true) const;

  // An orthographic view from above without the ceilings, north up (+y is up
  // in the image), `pixels_per_metre` resolution, with a `margin_m` border.
  // Pixel (u, v) shows world point (x0 + (u + 0.5) / ppm, y1 - (v + 0.5) / ppm).
  struct TopDownMap {
    RgbImage image;
    double x0 = 0, y1 = 0, pixels_per_metre = 1;
    Eigen::Vector2d ToPixel(const Eigen::Vector2d& xy) const {
      return {(xy.x() - x0) * pixels_per_metre - 0.5, (y1 - xy.y()) * pixels_per_metre - 0.5};
    }
  };
  TopDownMap RenderTopDown(double pixels_per_metre, double margin_m = 0.3,
                           int num_threads = 0) const;

  const Scene& scene() const { return scene_; }

 private:
  struct Impl;
  const Scene& scene_;
  std::unique_ptr<Impl> impl_;
};

// An RGB-D sensor's depth error model (after Nguyen et al. 2012 for the
// Kinect): axial noise sigma(z) = base_sigma + quadratic * (z - z0)^2, depth
// missing where the surface is seen at a grazing angle, and random dropouts.
struct DepthNoiseOptions {
  double base_sigma = 0.0012;  // metres
  double quadratic = 0.0019;   // metres per metre^2
  double z0 = 0.4;             // metres
  // Depth is dropped where the angle between the ray and the normal exceeds this.
  double grazing_angle_deg = 75.0;
  // Probability that a valid pixel is dropped at random.
  double dropout = 0.002;

  void Check() const;
};

// Noisy depth from clean depth and incidence; deterministic for a `seed`.
DepthImage ApplyDepthNoise(const DepthImage& depth, const Image<float>& incidence,
                           const DepthNoiseOptions& options, std::uint64_t seed);

}  // namespace magist3r::synthetic
