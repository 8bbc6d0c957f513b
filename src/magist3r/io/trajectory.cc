#include "magist3r/io/trajectory.h"

#include <cmath>
#include <fstream>

#include "magist3r/io/file_utils.h"
#include "magist3r/util/check.h"
#include "magist3r/util/strings.h"

namespace magist3r {

Rigid3d WorldFromCamMatrix(const Eigen::Matrix4d& m, const std::string& where) {
  const Eigen::Matrix3d R = m.topLeftCorner<3, 3>();
  const double ortho = (R.transpose() * R - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff();
  MAGIST3R_REQUIRE(ortho < 1e-2 && R.determinant() > 0, where,
                   ": the upper-left 3x3 block is not a rotation matrix");
  MAGIST3R_REQUIRE((m.row(3) - Eigen::RowVector4d(0, 0, 0, 1)).cwiseAbs().maxCoeff() < 1e-6, where,
                   ": the last row of the 4x4 matrix must be 0 0 0 1");
  return Rigid3d::FromMatrix4(m);
}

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
