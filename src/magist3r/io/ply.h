// PLY point clouds: written as binary little-endian with
//   float x y z, uchar red green blue (if colours), float confidence (if any).
// The reader accepts binary little-endian and ASCII PLY files with float or
// double x/y/z and optional uchar colours and float confidence; other vertex
// properties are skipped. Errors name the file and the problem.
#pragma once

#include <string>

#include "magist3r/geometry/point_cloud.h"

namespace magist3r {

void WritePly(const std::string& path, const PointCloud& cloud);
PointCloud ReadPly(const std::string& path);

}  // namespace magist3r
