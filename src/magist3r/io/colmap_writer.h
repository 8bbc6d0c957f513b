// COLMAP text model (cameras.txt, images.txt, points3D.txt), so a
// reconstruction can go on into other tools (Gaussian splatting, MVS).
//   cameras.txt:  CAMERA_ID PINHOLE WIDTH HEIGHT fx fy cx cy
//   images.txt:   IMAGE_ID QW QX QY QZ TX TY TZ CAMERA_ID NAME  (cam_from_world)
//                 followed by an empty 2D-points line
//   points3D.txt: POINT3D_ID X Y Z R G B ERROR(=0) with an empty track
// Ids are 1-based positions in the vectors below.
//
// Pixel convention: COLMAP puts the centre of the top-left pixel at (0.5, 0.5),
// this project (geometry/camera.h, OpenCV) at (0, 0). The writer adds 0.5 to
// cx and cy, the reader subtracts it, so a PinholeCamera round-trips unchanged.
#pragma once

#include <string>
#include <vector>

#include "magist3r/geometry/camera.h"
#include "magist3r/geometry/point_cloud.h"
#include "magist3r/geometry/rigid3d.h"

namespace magist3r {

struct ColmapImage {
  // File name relative to COLMAP's image folder, e.g. "agent1/frame000012.jpg".
  // Must not contain whitespace at either end or line breaks.
  std::string name;
  // Index into ColmapModel::cameras.
  int camera_index = 0;
  Rigid3d world_from_cam;
};

struct ColmapModel {
  std::vector<PinholeCamera> cameras;
  std::vector<ColmapImage> images;
  // Points without colours are written grey (128).
  PointCloud points;
};

// Writes the three files into `folder` (created if missing).
void WriteColmapTextModel(const std::string& folder, const ColmapModel& model);
// Reads a text model written by WriteColmapTextModel or by COLMAP (PINHOLE and
// SIMPLE_PINHOLE cameras; other models throw naming the model). Cameras and
// images keep their order in the files; images refer to cameras by id. Point
// tracks and 2D points are skipped. Errors name the file and line.
ColmapModel ReadColmapTextModel(const std::string& folder);

}  // namespace magist3r
