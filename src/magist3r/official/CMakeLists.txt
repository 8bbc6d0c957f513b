# The official MAGiSt3R pipeline's logic around MAGMA (windows, keyframes,
# references, registration and its gates, the pose graph of windows), torch-free.
magist3r_library(official
  SOURCES registration.cc keyframes.cc pose_graph.cc reconstructor.cc point_map_features.cc
  DEPS magist3r_frontend magist3r_backend magist3r_geometry magist3r_util Eigen3::Eigen)
magist3r_test(official_test SOURCES official_test.cc DEPS magist3r_official magist3r_testing)
if(TARGET magist3r_nn)
  magist3r_test(official_magma_test SOURCES official_magma_test.cc DEPS magist3r_official magist3r_nn)
endif()
if(TARGET magist3r_nn)
  magist3r_test(official_reconstruct_test SOURCES official_reconstruct_test.cc
    DEPS magist3r_official magist3r_nn magist3r_testing magist3r_io)
endif()
