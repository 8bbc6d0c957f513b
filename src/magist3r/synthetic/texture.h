// Procedural textures: the albedo of a material at a surface point, computed
// from the point itself (no texture images). Deterministic and thread-safe.
#pragma once

#include <cstdint>

#include <Eigen/Core>

#include "magist3r/synthetic/scene.h"

namespace magist3r::synthetic {

// Smooth value noise in [0, 1] (trilinear interpolation of hashed lattice
// values with a smoothstep fade).
float ValueNoise(const Eigen::Vector3f& p, std::uint64_t seed);
// Sum of `octaves` noise layers at doubling frequency, in [0, 1].
float FractalNoise(const Eigen::Vector3f& p, std::uint64_t seed, int octaves);

// Linear RGB albedo of `material` at world point `p` on a surface with unit
// normal `normal` (used to choose the texture plane).
Eigen::Vector3f EvaluateAlbedo(const Material& material, const Eigen::Vector3f& p,
                               const Eigen::Vector3f& normal);

}  // namespace magist3r::synthetic
