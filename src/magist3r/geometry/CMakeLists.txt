magist3r_library(geometry
  SOURCES camera.cc voxel_grid.cc
  DEPS magist3r_util Eigen3::Eigen)
magist3r_test(geometry_test SOURCES camera_test.cc voxel_grid_test.cc DEPS magist3r_geometry)
