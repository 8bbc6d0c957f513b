magist3r_library(frontend
  SOURCES window.cc point_map_source.cc resample.cc simulated_source.cc rgbd_source.cc
          submap.cc source_factory.cc
  DEPS magist3r_io magist3r_geometry Open3D::Open3D ${OpenCV_LIBS})
magist3r_test(frontend_test
  SOURCES window_test.cc simulated_source_test.cc submap_test.cc rgbd_source_test.cc
  DEPS magist3r_frontend magist3r_testing)
if(MAGIST3R_BUILD_TESTS)
  magist3r_library(testing SOURCES testing_scene.cc DEPS magist3r_io magist3r_geometry)
endif()
