#include <gtest/gtest.h>

#include "magist3r/geometry/voxel_grid.h"
#include "magist3r/util/check.h"

namespace magist3r {
namespace {

TEST(VoxelDownsample, AveragesPerVoxel) {
  PointCloud c;
  c.points = {{0.1f, 0.1f, 0.1f}, {0.3f, 0.3f, 0.3f}, {1.5f, 0.1f, 0.1f}, {NAN, 0, 0}};
  c.colors = {Color3u8(0, 0, 0), Color3u8(100, 200, 50), Color3u8(1, 2, 3), Color3u8(9, 9, 9)};
  c.confidence = {1, 3, 5, 7};
  const PointCloud d = VoxelDownsample(c, 1.0);
  ASSERT_EQ(d.size(), 2u);
  EXPECT_NEAR(d.points[0].x(), 0.2f, 1e-6);
  EXPECT_EQ(d.colors[0], Color3u8(50, 100, 25));
  EXPECT_FLOAT_EQ(d.confidence[0], 2.0f);
  EXPECT_NEAR(d.points[1].x(), 1.5f, 1e-6);
  EXPECT_THROW(VoxelDownsample(c, 0.0), Error);
}

TEST(VoxelDownsample, BudgetIsRespected) {
  PointCloud c;
  for (int i = 0; i < 100; ++i)
    for (int j = 0; j < 100; ++j) c.points.emplace_back(i * 0.01f, j * 0.01f, 0.f);
  double voxel = 0;
  const PointCloud d = VoxelDownsampleToBudget(c, 0.005, 500, &voxel);
  EXPECT_LE(d.size(), 500u);
  EXPECT_GT(d.size(), 100u);
  EXPECT_GT(voxel, 0.005);
}

}  // namespace
}  // namespace magist3r
