#include "magist3r/geometry/fisheye624.h"

#include <cmath>
#include <limits>

#include <Eigen/LU>

namespace magist3r {

namespace {

// The tangential and thin-prism terms added to [x_r, y_r].
Eigen::Vector2d Distort(const Fisheye624& m, const Eigen::Vector2d& xr) {
  const double rd2 = xr.squaredNorm();
  const Eigen::Vector2d p(m.p[0], m.p[1]);
  Eigen::Vector2d uv = xr + 2.0 * xr.dot(p) * xr + rd2 * p;
  uv.x() += m.s[0] * rd2 + m.s[1] * rd2 * rd2;
  uv.y() += m.s[2] * rd2 + m.s[3] * rd2 * rd2;
  return uv;
}

// d Distort / d xr.
Eigen::Matrix2d DistortJacobian(const Fisheye624& m, const Eigen::Vector2d& xr) {
  const double rd2 = xr.squaredNorm();
  const Eigen::Vector2d p(m.p[0], m.p[1]);
  Eigen::Matrix2d J = Eigen::Matrix2d::Identity() * (1.0 + 2.0 * xr.dot(p));
  J += 2.0 * xr * p.transpose() + 2.0 * p * xr.transpose();
  const double d0 = m.s[0] + 2.0 * m.s[1] * rd2, d1 = m.s[2] + 2.0 * m.s[3] * rd2;
  J.row(0) += 2.0 * d0 * xr.transpose();
  J.row(1) += 2.0 * d1 * xr.transpose();
  return J;
}

}  // namespace

Fisheye624 Fisheye624::FromParams(const std::array<double, 15>& q) {
  Fisheye624 m;
  m.f = q[0];
  m.cx = q[1];
  m.cy = q[2];
  for (int i = 0; i < 6; ++i) m.k[i] = q[3 + i];
  m.p = {q[9], q[10]};
  for (int i = 0; i < 4; ++i) m.s[i] = q[11 + i];
  return m;
}

Eigen::Vector2d Fisheye624::Project(const Eigen::Vector3d& pc) const {
  const Eigen::Vector2d ab = pc.head<2>() / pc.z();
  const double r = ab.norm();
  const double th = std::atan(r), th2 = th * th;
  double radial = 1.0, power = th2;
  for (double ki : k) {
    radial += power * ki;
    power *= th2;
  }
  const double th_over_r = r < std::numeric_limits<double>::epsilon() ? 1.0 : th / r;
  const Eigen::Vector2d uv = Distort(*this, radial * th_over_r * ab);
  return {f * uv.x() + cx, f * uv.y() + cy};
}

Eigen::Vector3d Fisheye624::Unproject(const Eigen::Vector2d& pixel) const {
  const Eigen::Vector2d uv((pixel.x() - cx) / f, (pixel.y() - cy) / f);
  Eigen::Vector2d xr = uv;
  for (int it = 0; it < 50; ++it) {
    const Eigen::Vector2d step = DistortJacobian(*this, xr).inverse() * (uv - Distort(*this, xr));
    xr += step;
    if (step.norm() < 1e-12) break;
  }
  const double rd = xr.norm();
  if (rd == 0) return Eigen::Vector3d::UnitZ();
  // th (1 + k0 th^2 + ...) = rd for th.
  double th = rd;
  for (int it = 0; it < 50; ++it) {
    const double th2 = th * th;
    double value = 1.0, slope = 1.0, power = th2;
    for (int i = 0; i < 6; ++i) {
      value += power * k[i];
      slope += (2 * i + 3) * k[i] * power;
      power *= th2;
    }
    const double step = (rd - value * th) / slope;
    th += step;
    if (std::abs(step) < 1e-14) break;
    if (std::abs(th) >= M_PI / 2) th = 0.999 * M_PI / 2;
  }
  const Eigen::Vector2d ab = std::tan(th) / rd * xr;
  return {ab.x(), ab.y(), 1.0};
}

Fisheye624 Fisheye624::Scaled(double scale) const {
  Fisheye624 m = *this;
  m.f *= scale;
  m.cx = scale * (cx + 0.5) - 0.5;
  m.cy = scale * (cy + 0.5) - 0.5;
  return m;
}

}  // namespace magist3r
