# Training data for MAGMA (merges with ground truth from sequences with depth
# and poses); the trainer itself is nn/magma/magma_trainer.h. Needs LibTorch
# for the trainer's sample type, so it exists only in torch builds.
if(NOT TARGET magist3r_nn)
  return()
endif()
magist3r_library(training
  SOURCES magma_samples.cc
  DEPS magist3r_official magist3r_nn magist3r_io magist3r_util Eigen3::Eigen)
magist3r_test(training_test SOURCES magma_samples_test.cc backbone_training_test.cc
  DEPS magist3r_training magist3r_nn magist3r_synthetic magist3r_frontend magist3r_testing magist3r_io ${OpenCV_LIBS})
