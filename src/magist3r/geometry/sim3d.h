// Similarity transforms: p -> scale * R p + t. Used where scale is unknown
// (monocular submaps). Named `tgt_from_src` like Rigid3d.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "magist3r/geometry/rigid3d.h"

namespace magist3r {

struct Sim3d {
  double scale = 1.0;
  Eigen::Quaterniond rotation = Eigen::Quaterniond::Identity();
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();

  Sim3d() = default;
  Sim3d(double s, const Eigen::Quaterniond& q, const Eigen::Vector3d& t)
      : scale(s), rotation(q.normalized()), translation(t) {}
  Sim3d(double s, const Eigen::Matrix3d& R, const Eigen::Vector3d& t)
      : scale(s), rotation(Eigen::Quaterniond(R).normalized()), translation(t) {}
  explicit Sim3d(const Rigid3d& r) : scale(1.0), rotation(r.rotation), translation(r.translation) {}

  static Sim3d Identity() { return Sim3d(); }
  // From [sR | t]; the scale is the cube root of det(sR).
  static Sim3d FromMatrix(const Matrix3x4d& m) {
    const Eigen::Matrix3d sR = m.leftCols<3>();
    const double s = std::cbrt(sR.determinant());
    return Sim3d(s, Eigen::Matrix3d(sR / s), Eigen::Vector3d(m.col(3)));
  }

  Eigen::Matrix3d RotationMatrix() const { return rotation.toRotationMatrix(); }
  Matrix3x4d ToMatrix() const {
    Matrix3x4d m;
    m.leftCols<3>() = scale * RotationMatrix();
    m.col(3) = translation;
    return m;
  }
  Eigen::Matrix4d ToMatrix4() const {
    Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
    m.topRows<3>() = ToMatrix();
    return m;
  }
  // The rigid part (rotation and translation, scale dropped).
  Rigid3d ToRigid() const { return Rigid3d(rotation, translation); }

  Sim3d Inverse() const {
    const Eigen::Quaterniond qi = rotation.conjugate();
    return Sim3d(1.0 / scale, qi, -(qi * translation) / scale);
  }

  Eigen::Vector3d operator*(const Eigen::Vector3d& p) const {
    return scale * (rotation * p) + translation;
  }
  Sim3d operator*(const Sim3d& b) const {
    return Sim3d(scale * b.scale, rotation * b.rotation, scale * (rotation * b.translation) + translation);
  }
  // Moves a camera pose: (tgt_from_src * src_from_cam) for a rigid pose. The
  // result is rigid: the camera's own frame is unscaled, its centre moves.
  Rigid3d TransformPose(const Rigid3d& src_from_cam) const {
    return Rigid3d(rotation * src_from_cam.rotation, (*this) * src_from_cam.translation);
  }
};

// Interpolation: slerp on rotation, linear on translation, geometric on scale.
inline Sim3d Interpolate(const Sim3d& a, const Sim3d& b, double t) {
  return Sim3d(std::pow(a.scale, 1.0 - t) * std::pow(b.scale, t), a.rotation.slerp(t, b.rotation),
               (1.0 - t) * a.translation + t * b.translation);
}

}  // namespace magist3r
