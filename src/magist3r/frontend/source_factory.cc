#include "magist3r/frontend/source_factory.h"

#include "magist3r/util/check.h"
#ifdef MAGIST3R_HAVE_VGGT
#include "magist3r/frontend/vggt_omega_source.h"
#include "magist3r/frontend/vggt_source.h"
#endif

namespace magist3r {

std::string PointMapSourceNames() {
#ifdef MAGIST3R_HAVE_VGGT
  return "simulated, rgbd, vggt, vggt-omega";
#else
  return "simulated, rgbd (this build has no LibTorch, so no vggt or vggt-omega)";
#endif
}

void PointMapSourceOptions::Check() const {
  if (name == "simulated") {
    simulated.Check();
  } else if (name == "rgbd") {
    rgbd.Check();
#ifdef MAGIST3R_HAVE_VGGT
  } else if (name == "vggt") {
    vggt.Check();
  } else if (name == "vggt-omega") {
    vggt_omega.Check();
#endif
  } else {
    ThrowError("unknown point-map source '", name, "' (option --source): expected one of ",
               PointMapSourceNames());
  }
}

std::unique_ptr<PointMapSource> CreatePointMapSource(const PointMapSourceOptions& options) {
  options.Check();
  if (options.name == "simulated") return std::make_unique<SimulatedSource>(options.simulated);
#ifdef MAGIST3R_HAVE_VGGT
  if (options.name == "vggt") return std::make_unique<VggtSource>(options.vggt);
  if (options.name == "vggt-omega") return std::make_unique<VggtOmegaSource>(options.vggt_omega);
#endif
  return std::make_unique<RgbdSource>(options.rgbd);
}

}  // namespace magist3r
