// The run as a GLB file (binary glTF 2.0) that standard viewers open: the
// point cloud (POINTS with COLOR_0), each trajectory (LINE_STRIP) and camera
// frusta (LINES) in its agent's colour. The root node turns the world's
// y-down camera convention into glTF's y-up.
#pragma once

#include <string>

#include "magist3r/viewer/viewer_scene.h"

namespace magist3r {

// Throws magist3r::Error naming `path` when it cannot be written.
void WriteGlb(const std::string& path, const ViewerScene& scene);

}  // namespace magist3r
