#include "magist3r/synthetic/texture.h"

#include <algorithm>
#include <cmath>

#include "magist3r/synthetic/random.h"

namespace magist3r::synthetic {
namespace {

using Eigen::Vector2f;
using Eigen::Vector3f;

inline float Lattice(std::int64_t x, std::int64_t y, std::int64_t z, std::uint64_t seed) {
  std::uint64_t h = seed ^ (static_cast<std::uint64_t>(x) * 0x8da6b343ULL);
  h ^= static_cast<std::uint64_t>(y) * 0xd8163841ULL;
  h ^= static_cast<std::uint64_t>(z) * 0xcb1ab31fULL;
  return static_cast<float>(Mix64(h) >> 40) * (1.0f / 16777216.0f);
}
inline float Hash2(std::int64_t a, std::int64_t b, std::uint64_t seed) {
  return Lattice(a, b, 0x5bd1e995, seed);
}
inline float Fade(float t) { return t * t * (3.0f - 2.0f * t); }
inline float Fract(float x) { return x - std::floor(x); }
inline Vector3f Mix(const Vector3f& a, const Vector3f& b, float t) { return a + (b - a) * t; }

// Texture-plane coordinates: the two axes orthogonal to the dominant normal axis.
inline Vector2f PlaneCoords(const Vector3f& p, const Vector3f& n) {
  const Vector3f a = n.cwiseAbs();
  if (a.z() >= a.x() && a.z() >= a.y()) return {p.x(), p.y()};
  if (a.x() >= a.y()) return {p.y(), p.z()};
  return {p.x(), p.z()};
}

Vector3f WoodGrain(const Material& m, const Vector3f& q) {
  // Rings around an axis parallel to m.axis, distorted by noise.
  const int ax = std::clamp(m.axis, 0, 2);
  const int a1 = (ax + 1) % 3, a2 = (ax + 2) % 3;
  Vector3f stretched = q;
  stretched[ax] *= 0.08f;  // grain is long along the axis
  const float n = FractalNoise(stretched * 6.0f, m.seed, 3);
  const float r = std::sqrt(q[a1] * q[a1] * 0.6f + q[a2] * q[a2] * 0.4f + 1.0f);
  const float ring = Fract(r / std::max(m.scale, 1e-3f) + 4.0f * n);
  const float sr = std::sin(ring * 3.14159265f);
  const float profile = sr * sr;
  const float fine = ValueNoise(stretched * 60.0f, m.seed + 7);
  return Mix(m.color_a, m.color_b, 0.75f * profile + 0.25f * fine);
}

Vector3f Planks(const Material& m, const Vector3f& q, const Vector3f& n) {
  const Vector2f uv = PlaneCoords(q, n);
  const float along = m.axis == 0 ? uv.x() : uv.y();
  const float across = m.axis == 0 ? uv.y() : uv.x();
  const float w = std::max(m.scale, 0.02f);
  const float length = 1.2f;
  const auto row = static_cast<std::int64_t>(std::floor(across / w));
  const float shift = Hash2(row, 1, m.seed) * length;
  const float a = along + shift;
  const auto col = static_cast<std::int64_t>(std::floor(a / length));
  const float tint = 0.8f + 0.4f * Hash2(row, col, m.seed + 3);
  Material grain = m;
  grain.axis = 0;
  grain.scale = 0.035f;
  grain.seed = m.seed ^ static_cast<std::uint64_t>(row * 131 + col);
  Vector3f c = WoodGrain(grain, Vector3f(a, across * 3.0f, 0.3f * static_cast<float>(row))) * tint;
  const float fa = Fract(a / length) * length;
  const float fw = Fract(across / w) * w;
  if (fa < 0.004f || fw < 0.003f) c *= 0.45f;  // seams
  return c;
}

Vector3f Tiles(const Material& m, const Vector3f& q, const Vector3f& n) {
  const Vector2f uv = PlaneCoords(q, n);
  const float s = std::max(m.scale, 0.02f);
  const auto i = static_cast<std::int64_t>(std::floor(uv.x() / s));
  const auto j = static_cast<std::int64_t>(std::floor(uv.y() / s));
  const float fx = Fract(uv.x() / s) * s, fy = Fract(uv.y() / s) * s;
  const float grout = 0.004f + 0.01f * s;
  if (fx < grout || fy < grout) return Vector3f(0.55f, 0.53f, 0.5f) * 0.8f;
  const bool checker = ((i + j) & 1) != 0;
  Vector3f base = checker ? m.color_b : m.color_a;
  const float tint = 0.9f + 0.2f * Hash2(i, j, m.seed);
  const float speckle = 0.94f + 0.12f * ValueNoise(Vector3f(uv.x(), uv.y(), 0.5f) * 40.0f, m.seed + 1);
  return base * tint * speckle;
}

Vector3f Carpet(const Material& m, const Vector3f& q) {
  const float f = 1.0f / std::max(m.scale, 1e-3f);
  const float coarse = ValueNoise(q * f * 0.15f, m.seed);
  const float fine = FractalNoise(q * f, m.seed + 11, 2);
  return Mix(m.color_a, m.color_b, std::clamp(0.6f * fine + 0.6f * coarse - 0.3f, 0.0f, 1.0f));
}

Vector3f Paint(const Material& m, const Vector3f& q) {
  const float v = ValueNoise(q / std::max(m.scale, 0.1f), m.seed);
  return Mix(m.color_a, m.color_b, 0.5f * v);
}

Vector3f Books(const Material& m, const Vector3f& q) {
  const int ax = std::clamp(m.axis, 0, 2);
  const float s = std::max(m.scale, 0.01f);
  // Spines of varying width: warp the coordinate before cutting.
  const float x = q[ax] / s;
  const auto k = static_cast<std::int64_t>(std::floor(x + 0.4f * std::sin(x * 1.7f)));
  const float h = Hash2(k, 2, m.seed);
  Vector3f c;
  // A random hue around the two base colours.
  const float r = Hash2(k, 5, m.seed), g = Hash2(k, 6, m.seed), b = Hash2(k, 7, m.seed);
  c = Mix(m.color_a, m.color_b, h);
  c = Mix(c, Vector3f(r, g, b) * 0.85f, 0.45f);
  const float fx = Fract(x + 0.4f * std::sin(x * 1.7f));
  if (fx < 0.06f || fx > 0.94f) c *= 0.5f;
  // A label band at a random height.
  const float z = q.z();
  const float band = Fract(z * 7.0f + h * 3.0f);
  if (band < 0.12f) c = Mix(c, Vector3f(0.9f, 0.85f, 0.7f), 0.7f);
  return c;
}

bool InShape(const PaintingShape& s, const Vector2f& uv) {
  const Vector2f d = uv - s.center;
  const float ca = std::cos(s.angle), sa = std::sin(s.angle);
  const Vector2f r(ca * d.x() + sa * d.y(), -sa * d.x() + ca * d.y());
  const Vector2f hs = s.half_size.cwiseMax(1e-3f);
  switch (s.type) {
    case PaintingShape::kDisk: {
      const Vector2f e = r.cwiseQuotient(hs);
      return e.squaredNorm() <= 1.0f;
    }
    case PaintingShape::kRect:
      return std::abs(r.x()) <= hs.x() && std::abs(r.y()) <= hs.y();
    case PaintingShape::kStripe:
      return std::abs(r.y()) <= 0.25f * hs.y();
    case PaintingShape::kTriangle: {
      const float t = (r.y() + hs.y()) / (2 * hs.y());
      return t >= 0 && t <= 1 && std::abs(r.x()) <= hs.x() * (1 - t);
    }
  }
  return false;
}

Vector3f Painting(const Material& m, const Vector3f& p) {
  const Vector3f d = p - m.origin;
  const float su = m.u_axis.squaredNorm(), sv = m.v_axis.squaredNorm();
  const Vector2f uv(d.dot(m.u_axis) / std::max(su, 1e-9f), d.dot(m.v_axis) / std::max(sv, 1e-9f));
  const float border = 0.04f;
  if (uv.x() < border || uv.y() < border || uv.x() > 1 - border || uv.y() > 1 - border)
    return m.color_b;  // the frame
  Vector3f c = Mix(m.color_a, m.color_a * 0.6f, uv.y());
  for (const PaintingShape& s : m.shapes)
    if (InShape(s, uv)) c = s.color;
  // Canvas grain.
  return c * (0.92f + 0.16f * ValueNoise(Vector3f(uv.x(), uv.y(), 0) * 150.0f, m.seed));
}

}  // namespace

float ValueNoise(const Vector3f& p, std::uint64_t seed) {
  const float fx = std::floor(p.x()), fy = std::floor(p.y()), fz = std::floor(p.z());
  const auto x = static_cast<std::int64_t>(fx), y = static_cast<std::int64_t>(fy),
             z = static_cast<std::int64_t>(fz);
  const float tx = Fade(p.x() - fx), ty = Fade(p.y() - fy), tz = Fade(p.z() - fz);
  auto lerp = [](float a, float b, float t) { return a + (b - a) * t; };
  const float c000 = Lattice(x, y, z, seed), c100 = Lattice(x + 1, y, z, seed);
  const float c010 = Lattice(x, y + 1, z, seed), c110 = Lattice(x + 1, y + 1, z, seed);
  const float c001 = Lattice(x, y, z + 1, seed), c101 = Lattice(x + 1, y, z + 1, seed);
  const float c011 = Lattice(x, y + 1, z + 1, seed), c111 = Lattice(x + 1, y + 1, z + 1, seed);
  return lerp(lerp(lerp(c000, c100, tx), lerp(c010, c110, tx), ty),
              lerp(lerp(c001, c101, tx), lerp(c011, c111, tx), ty), tz);
}

float FractalNoise(const Vector3f& p, std::uint64_t seed, int octaves) {
  float sum = 0, amp = 0.5f, norm = 0;
  Vector3f q = p;
  for (int i = 0; i < octaves; ++i) {
    sum += amp * ValueNoise(q, seed + static_cast<std::uint64_t>(i) * 977);
    norm += amp;
    amp *= 0.5f;
    q *= 2.03f;
  }
  return sum / norm;
}

Vector3f EvaluateAlbedo(const Material& m, const Vector3f& p, const Vector3f& normal) {
  if (m.kind == TextureKind::kPainting) return Painting(m, p);
  const Vector3f q = p - m.origin;
  switch (m.kind) {
    case TextureKind::kPaint: return Paint(m, q);
    case TextureKind::kWood: return WoodGrain(m, q);
    case TextureKind::kPlanks: return Planks(m, q, normal);
    case TextureKind::kTiles: return Tiles(m, q, normal);
    case TextureKind::kCarpet: return Carpet(m, q);
    case TextureKind::kBooks: return Books(m, q);
    case TextureKind::kPainting: break;
  }
  return m.color_a;
}

}  // namespace magist3r::synthetic
