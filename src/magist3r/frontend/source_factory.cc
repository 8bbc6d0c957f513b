#include "magist3r/frontend/source_factory.h"

#include "magist3r/util/check.h"

namespace magist3r {

std::string PointMapSourceNames() { return "simulated, rgbd"; }

void PointMapSourceOptions::Check() const {
  if (name == "simulated") {
    simulated.Check();
  } else if (name == "rgbd") {
    rgbd.Check();
  } else {
    ThrowError("unknown point-map source '", name, "' (option --source): expected one of ",
               PointMapSourceNames());
  }
}

std::unique_ptr<PointMapSource> CreatePointMapSource(const PointMapSourceOptions& options) {
  options.Check();
  if (options.name == "simulated") return std::make_unique<SimulatedSource>(options.simulated);
  return std::make_unique<RgbdSource>(options.rgbd);
}

}  // namespace magist3r
