#include "magist3r/io/trajectory.h"

#include <cmath>
#include <fstream>

#include "magist3r/io/file_utils.h"
#include "magist3r/util/check.h"
#include "magist3r/util/strings.h"

namespace magist3r {

Trajectory ReadTumTrajectory(const std::string& path) {
  RequireFile(path, "trajectory file");
  Trajectory trajectory;
  for (const TextLine& line : ReadDataLines(path)) {
    const std::string where = StrCat(path, ":", line.number);
    const std::vector<std::string> f = SplitWhitespace(line.text);
    MAGIST3R_REQUIRE(f.size() == 8, where,
                     ": expected 8 values (timestamp tx ty tz qx qy qz qw), got ", f.size());
    double v[8];
    for (int i = 0; i < 8; ++i) v[i] = ParseDouble(f[i], where);
    const Eigen::Quaterniond q(v[7], v[4], v[5], v[6]);  // w, x, y, z
    MAGIST3R_REQUIRE(q.norm() > 1e-6, where, ": quaternion has zero length");
    trajectory.push_back({v[0], Rigid3d(q, Eigen::Vector3d(v[1], v[2], v[3]))});
  }
  return trajectory;
}

void WriteTumTrajectory(const std::string& path, const Trajectory& trajectory) {
  std::ofstream out(path, std::ios::trunc);
  MAGIST3R_REQUIRE(out.good(), "cannot open ", path, " for writing");
  out << "# timestamp tx ty tz qx qy qz qw (world_from_cam, camera-to-world)\n";
  for (const TimedPose& p : trajectory) {
    const Eigen::Quaterniond& q = p.world_from_cam.rotation;
    const Eigen::Vector3d& t = p.world_from_cam.translation;
    out << FormatDouble(p.timestamp) << ' ' << FormatDouble(t.x()) << ' ' << FormatDouble(t.y())
        << ' ' << FormatDouble(t.z()) << ' ' << FormatDouble(q.x()) << ' ' << FormatDouble(q.y())
        << ' ' << FormatDouble(q.z()) << ' ' << FormatDouble(q.w()) << '\n';
  }
  out.close();
  MAGIST3R_REQUIRE(!out.fail(), "failed writing ", path);
}

}  // namespace magist3r
