// Colour palettes of the generated scenes.
#include "magist3r/synthetic/scene_parts.h"

#include <cmath>

namespace magist3r::synthetic::detail {

// --------------------------------------------------------------- palettes --
Vector3f Jitter(Rng& rng, const Vector3f& c, double amount) {
  Vector3f out;
  const double s = 1.0 + rng.Uniform(-amount, amount);
  for (int k = 0; k < 3; ++k)
    out[k] = static_cast<float>(std::clamp(c[k] * s * (1.0 + rng.Uniform(-amount, amount) * 0.5),
                                           0.02, 0.98));
  return out;
}

Vector3f PickColor(Rng& rng, const std::vector<Vector3f>& palette, double jitter) {
  return Jitter(rng, palette[rng.UniformInt(0, static_cast<int>(palette.size()) - 1)], jitter);
}

const std::vector<Vector3f>& PaintPalette() {
  static const std::vector<Vector3f> p = {
      {0.85f, 0.83f, 0.78f}, {0.80f, 0.78f, 0.72f}, {0.72f, 0.76f, 0.80f}, {0.70f, 0.78f, 0.70f},
      {0.86f, 0.80f, 0.70f}, {0.78f, 0.74f, 0.78f}, {0.66f, 0.68f, 0.70f}, {0.88f, 0.86f, 0.84f}};
  return p;
}
const std::vector<Vector3f>& WoodPalette() {
  static const std::vector<Vector3f> p = {
      {0.62f, 0.42f, 0.24f}, {0.45f, 0.28f, 0.15f}, {0.72f, 0.56f, 0.36f}, {0.35f, 0.20f, 0.12f},
      {0.78f, 0.64f, 0.46f}};
  return p;
}
const std::vector<Vector3f>& TilePalette() {
  static const std::vector<Vector3f> p = {
      {0.85f, 0.85f, 0.82f}, {0.55f, 0.55f, 0.56f}, {0.70f, 0.40f, 0.28f}, {0.35f, 0.45f, 0.60f},
      {0.20f, 0.22f, 0.24f}, {0.80f, 0.74f, 0.60f}};
  return p;
}
const std::vector<Vector3f>& FabricPalette() {
  static const std::vector<Vector3f> p = {
      {0.45f, 0.46f, 0.50f}, {0.25f, 0.32f, 0.50f}, {0.62f, 0.55f, 0.44f}, {0.55f, 0.18f, 0.16f},
      {0.25f, 0.42f, 0.32f}, {0.70f, 0.66f, 0.60f}};
  return p;
}
const std::vector<Vector3f>& VividPalette() {
  static const std::vector<Vector3f> p = {
      {0.85f, 0.20f, 0.15f}, {0.95f, 0.70f, 0.10f}, {0.15f, 0.45f, 0.80f}, {0.10f, 0.60f, 0.35f},
      {0.55f, 0.25f, 0.65f}, {0.95f, 0.50f, 0.20f}, {0.10f, 0.10f, 0.12f}, {0.92f, 0.90f, 0.85f},
      {0.40f, 0.75f, 0.85f}, {0.80f, 0.45f, 0.60f}};
  return p;
}

}  // namespace magist3r::synthetic::detail
