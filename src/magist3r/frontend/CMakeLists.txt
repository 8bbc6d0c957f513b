set(_frontend_vggt_sources "")
if(TARGET magist3r_nn)
  set(_frontend_vggt_sources vggt_source.cc vggt_omega_source.cc)
endif()
magist3r_library(frontend
  SOURCES window.cc point_map_source.cc resample.cc simulated_source.cc rgbd_source.cc
          submap.cc source_factory.cc ${_frontend_vggt_sources}
  DEPS magist3r_io magist3r_geometry Open3D::Open3D ${OpenCV_LIBS})
if(TARGET magist3r_nn)
  target_link_libraries(magist3r_frontend PUBLIC magist3r_nn)
  target_compile_definitions(magist3r_frontend PUBLIC MAGIST3R_HAVE_VGGT)
  magist3r_test(vggt_source_test SOURCES vggt_source_test.cc DEPS magist3r_frontend magist3r_testing)
endif()
magist3r_test(frontend_test
  SOURCES window_test.cc simulated_source_test.cc submap_test.cc rgbd_source_test.cc
  DEPS magist3r_frontend magist3r_testing)
