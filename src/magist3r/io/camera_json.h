// camera.json: the intrinsics of a dataset, overriding a reader's defaults.
//   {"width": 1200, "height": 680, "fx": 600, "fy": 600, "cx": 599.5, "cy": 339.5,
//    "depth_scale": 6553.5}
// cx, cy follow the OpenCV pixel-centre convention of geometry/camera.h.
// "depth_scale" (metres = depth PNG value / depth_scale) is optional.
#pragma once

#include <optional>
#include <string>

#include "magist3r/geometry/camera.h"

namespace magist3r {

struct CameraFile {
  PinholeCamera camera;
  std::optional<double> depth_scale;
};

// Throws magist3r::Error naming the file and the missing or bad field.
CameraFile ReadCameraJson(const std::string& path);
void WriteCameraJson(const std::string& path, const PinholeCamera& camera,
                     std::optional<double> depth_scale = std::nullopt);

}  // namespace magist3r
