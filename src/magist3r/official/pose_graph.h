// The official MAGiSt3R pipeline's pose graph (ZoranGong/magist3r d28279d8:
// magist3r/pgo.py and recon.py's run_pgo) on magist3r's Ceres optimiser: one
// Sim(3) node per window (global_from_window), an edge per anchor estimate
// (information 1 / max(rel_residual^2, 1e-6)) and per loop (information
// lam * quality, lam = 0.02 * median anchor information / median loop
// quality), each residual Log(Z^-1 T_i^-1 T_j) with an isotropic information,
// Cauchy loss at 2.0, 20 Levenberg-Marquardt iterations, node 0 held (pgo.py
// holds it with a prior of weight 1e4; here it is fixed).
#pragma once

#include <map>
#include <string>
#include <vector>

#include "magist3r/geometry/sim3d.h"

namespace magist3r::official {

struct WindowEdge {
  int from = 0;          // the earlier window k (the edge's target)
  Sim3d global_from_local;  // window w's frame in the global frame as this edge measures it
  double weight = 0;     // rel_residual (anchors) or quality (loops), as recon.py keeps them
};

struct OfficialPgoResult {
  std::vector<Sim3d> nodes;        // optimised global_from_window
  std::vector<Sim3d> corrections;  // nodes[w] * initial[w]^-1, applied to window w's frames
  std::vector<double> anchor_information, loop_information;  // per edge, in map order
  std::string report;              // the optimiser's one-line report
};

// anchors[w] and loops[w]: the anchor and loop estimates of window w.
OfficialPgoResult OptimizeWindows(const std::vector<Sim3d>& nodes, const std::map<int, WindowEdge>& anchors,
                                  const std::map<int, WindowEdge>& loops);

}  // namespace magist3r::official
