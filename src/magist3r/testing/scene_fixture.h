// Generated scenes shared by the end-to-end tests: written once per test
// binary into a temporary folder (same seed, same bytes), removed at exit.
#pragma once

#include <string>

#include "magist3r/synthetic/simulate.h"

namespace magist3r::e2e {

// A small apartment: `rooms` rooms, `agents` agents, `frames` frames each,
// 256x144 images with a 90 degree field of view. Returns the dataset folder.
std::string GeneratedScene(const std::string& name, int rooms, int agents, int frames,
                           double overlap = 0.5, std::uint64_t seed = 7, int width = 256,
                           int height = 144, bool look_alike = false);

// A fresh empty folder under the binary's temporary root.
std::string TempFolder(const std::string& name);

}  // namespace magist3r::e2e
