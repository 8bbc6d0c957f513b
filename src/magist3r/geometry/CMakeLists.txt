magist3r_library(geometry
  SOURCES camera.cc
  DEPS magist3r_util Eigen3::Eigen)
magist3r_test(geometry_test SOURCES camera_test.cc DEPS magist3r_geometry)
