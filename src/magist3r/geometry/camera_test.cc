#include <cmath>

#include <gtest/gtest.h>

#include "magist3r/geometry/camera.h"
#include "magist3r/geometry/sim3d.h"
#include "magist3r/util/check.h"

namespace magist3r {
namespace {

TEST(PinholeCamera, ProjectUnprojectRoundTrip) {
  const PinholeCamera cam(600, 610, 599.5, 339.5, 1200, 680);
  const Eigen::Vector3d p(0.3, -0.2, 2.5);
  const Eigen::Vector2d uv = cam.Project(p);
  EXPECT_TRUE(cam.InImage(uv));
  EXPECT_LT((cam.Unproject(uv, p.z()) - p).norm(), 1e-12);
}

TEST(PinholeCamera, FovAndScaling) {
  const PinholeCamera cam = PinholeCamera::FromFov(640, 360, M_PI / 2);
  EXPECT_NEAR(cam.fx, 320.0, 1e-9);
  EXPECT_NEAR(cam.cx, 319.5, 1e-12);
  const PinholeCamera half = cam.Scaled(320, 180);
  EXPECT_NEAR(half.fx, 160.0, 1e-9);
  EXPECT_NEAR(half.cx, 159.5, 1e-12);  // still the image centre
  EXPECT_THROW(PinholeCamera(0, 1, 0, 0, 10, 10).Check("camera.json"), Error);
}

TEST(PinholeCamera, DepthToPointMapMarksInvalid) {
  const PinholeCamera cam(2, 2, 0.5, 0.5, 2, 2);
  const float depth[4] = {1.0f, 0.0f, 2.0f, NAN};
  const auto pts = DepthToPointMap(cam, depth);
  EXPECT_NEAR(pts[0].x(), -0.25f, 1e-6);
  EXPECT_NEAR(pts[2].z(), 2.0f, 1e-6);
  EXPECT_TRUE(std::isnan(pts[1].x()));
  EXPECT_TRUE(std::isnan(pts[3].x()));
}

TEST(Sim3d, GroupLaws) {
  const Sim3d a(1.7, Eigen::Quaterniond(Eigen::AngleAxisd(0.4, Eigen::Vector3d(1, 2, 3).normalized())),
                Eigen::Vector3d(0.1, -2, 3));
  const Sim3d b(0.6, Eigen::Quaterniond(Eigen::AngleAxisd(-1.1, Eigen::Vector3d(0, 1, 0))),
                Eigen::Vector3d(4, 5, -6));
  const Eigen::Vector3d p(0.3, 0.7, -0.2);
  EXPECT_LT(((a * b) * p - a * (b * p)).norm(), 1e-12);
  EXPECT_LT(((a * a.Inverse()) * p - p).norm(), 1e-12);
  EXPECT_LT((Sim3d::FromMatrix(a.ToMatrix()).ToMatrix() - a.ToMatrix()).norm(), 1e-12);
  const Rigid3d r = a.ToRigid();
  EXPECT_LT(((r * r.Inverse()) * p - p).norm(), 1e-12);
}

}  // namespace
}  // namespace magist3r
