// Rigid transforms in 3D. Named `tgt_from_src` (docs/design.md): for
// `world_from_cam`, `world_from_cam * p_cam` is the point in the world frame.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace magist3r {

using Matrix3x4d = Eigen::Matrix<double, 3, 4>;

struct Rigid3d {
  // Unit quaternion; always kept normalised by the constructors.
  Eigen::Quaterniond rotation = Eigen::Quaterniond::Identity();
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();

  Rigid3d() = default;
  Rigid3d(const Eigen::Quaterniond& q, const Eigen::Vector3d& t)
      : rotation(q.normalized()), translation(t) {}
  Rigid3d(const Eigen::Matrix3d& R, const Eigen::Vector3d& t)
      : rotation(Eigen::Quaterniond(R).normalized()), translation(t) {}

  static Rigid3d Identity() { return Rigid3d(); }
  // From [R | t] or a 4x4 homogeneous matrix (the last row is ignored).
  static Rigid3d FromMatrix(const Matrix3x4d& m) {
    return Rigid3d(Eigen::Matrix3d(m.leftCols<3>()), Eigen::Vector3d(m.col(3)));
  }
  static Rigid3d FromMatrix4(const Eigen::Matrix4d& m) {
    return FromMatrix(Matrix3x4d(m.topRows<3>()));
  }

  Eigen::Matrix3d RotationMatrix() const { return rotation.toRotationMatrix(); }
  Matrix3x4d ToMatrix() const {
    Matrix3x4d m;
    m.leftCols<3>() = RotationMatrix();
    m.col(3) = translation;
    return m;
  }
  Eigen::Matrix4d ToMatrix4() const {
    Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
    m.topRows<3>() = ToMatrix();
    return m;
  }

  Rigid3d Inverse() const {
    const Eigen::Quaterniond qi = rotation.conjugate();
    return Rigid3d(qi, -(qi * translation));
  }

  Eigen::Vector3d operator*(const Eigen::Vector3d& p) const { return rotation * p + translation; }
  // (a_from_b * b_from_c) = a_from_c.
  Rigid3d operator*(const Rigid3d& b) const {
    return Rigid3d(rotation * b.rotation, rotation * b.translation + translation);
  }
};

// Geodesic interpolation: slerp on rotation, linear on translation; t in [0,1].
inline Rigid3d Interpolate(const Rigid3d& a, const Rigid3d& b, double t) {
  return Rigid3d(a.rotation.slerp(t, b.rotation), (1.0 - t) * a.translation + t * b.translation);
}

// Angle of the relative rotation between a and b, in radians.
inline double RotationAngle(const Eigen::Quaterniond& a, const Eigen::Quaterniond& b) {
  return a.angularDistance(b);
}

}  // namespace magist3r
