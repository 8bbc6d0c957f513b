#include "magist3r/geometry/fisheye624.h"

#include <cmath>

#include <gtest/gtest.h>

namespace magist3r {
namespace {

// The Aria Synthetic Environments RGB camera at 704 x 704 (projectaria_tools'
// getAseRgbCalibration).
Fisheye624 AseCamera() {
  return Fisheye624::FromParams({297.6375381033778, 357.6599197217746, 349.1922497127481, 0.3650890375644368,
                                 -0.1738082418112771, -0.7534945484033189, 2.434788882752295, -2.57786220300886,
                                 0.8788483538598834, 0.0008005198595407136, -0.000294237814554143, 0., 0., 0., 0.});
}

TEST(Fisheye624, WithoutDistortionItIsTheEquidistantFisheye) {
  const Fisheye624 m = Fisheye624::FromParams({300, 350, 340, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0});
  const Eigen::Vector3d p(0.5, -0.2, 1.3);
  const double r = std::hypot(p.x() / p.z(), p.y() / p.z());
  const Eigen::Vector2d uv = m.Project(p);
  EXPECT_NEAR(uv.x(), 350 + 300 * std::atan(r) / r * p.x() / p.z(), 1e-9);
  EXPECT_NEAR(uv.y(), 340 + 300 * std::atan(r) / r * p.y() / p.z(), 1e-9);
  EXPECT_NEAR((m.Project(Eigen::Vector3d(0, 0, 2)) - Eigen::Vector2d(350, 340)).norm(), 0, 1e-12);
}

TEST(Fisheye624, EveryTermAsWrittenOut) {
  // Expected pixel computed term by term (radial polynomial, tangential,
  // thin prism) in a separate script from the model's equations.
  const Fisheye624 m = Fisheye624::FromParams(
      {300, 350, 340, 0.36, -0.17, -0.75, 2.4, -2.6, 0.88, 0.0008, -0.0003, 0.001, -0.002, 0.0015, 0.0005});
  const Eigen::Vector2d uv = m.Project(Eigen::Vector3d(0.4, -0.3, 1.0));
  EXPECT_NEAR(uv.x(), 468.82311092161274, 1e-9);
  EXPECT_NEAR(uv.y(), 251.05166865891442, 1e-9);
  // Scale-free in depth.
  EXPECT_NEAR((m.Project(Eigen::Vector3d(0.8, -0.6, 2.0)) - uv).norm(), 0, 1e-9);
}

TEST(Fisheye624, UnprojectInvertsProjectOverTheAseImage) {
  const Fisheye624 m = AseCamera();
  double worst = 0;
  for (int v = 20; v < 704; v += 37)
    for (int u = 20; u < 704; u += 37) {
      const Eigen::Vector2d px(u, v);
      if ((px - Eigen::Vector2d(m.cx, m.cy)).norm() > 1415.0 / 4.0) continue;  // the valid radius
      const Eigen::Vector3d ray = m.Unproject(px);
      ASSERT_GT(ray.z(), 0);
      worst = std::max(worst, (m.Project(ray) - px).norm());
    }
  EXPECT_LT(worst, 1e-6);
}

TEST(Fisheye624, ScaledImageKeepsPixelCentres) {
  const Fisheye624 m = AseCamera(), big = m.Scaled(2.0);
  const Eigen::Vector3d p(0.3, 0.2, 1.0);
  const Eigen::Vector2d a = m.Project(p), b = big.Project(p);
  EXPECT_NEAR(b.x(), 2 * (a.x() + 0.5) - 0.5, 1e-9);
  EXPECT_NEAR(b.y(), 2 * (a.y() + 0.5) - 0.5, 1e-9);
}

}  // namespace
}  // namespace magist3r
