// Creating point-map sources by name.
#pragma once

#include <memory>
#include <string>

#include "magist3r/frontend/point_map_source.h"
#include "magist3r/frontend/rgbd_source.h"
#include "magist3r/frontend/simulated_source.h"
#include "magist3r/frontend/vggt_omega_source.h"
#include "magist3r/nn/vggt/vggt_runner.h"

namespace magist3r {

struct PointMapSourceOptions {
  // "simulated", "rgbd", "vggt" or "vggt-omega" (the last two when built with LibTorch).
  std::string name = "simulated";
  SimulatedSourceOptions simulated;
  RgbdSourceOptions rgbd;
  VggtRunnerOptions vggt;
  VggtOmegaSourceOptions vggt_omega;

  void Check() const;
};

// Names CreatePointMapSource accepts.
std::string PointMapSourceNames();

// One source per agent (sources are not shared between threads).
std::unique_ptr<PointMapSource> CreatePointMapSource(const PointMapSourceOptions& options);

}  // namespace magist3r
