magist3r_library(geometry
  SOURCES camera.cc fisheye624.cc voxel_grid.cc lie.cc umeyama.cc ransac.cc
  DEPS magist3r_util Eigen3::Eigen)
magist3r_test(geometry_test SOURCES camera_test.cc fisheye624_test.cc voxel_grid_test.cc DEPS magist3r_geometry)
magist3r_test(lie_test SOURCES lie_test.cc DEPS magist3r_geometry)
magist3r_test(umeyama_test SOURCES umeyama_test.cc DEPS magist3r_geometry)
