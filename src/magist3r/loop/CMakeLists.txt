magist3r_library(loop
  SOURCES orb_features.cc orb_vocabulary.cc global_descriptor.cc keyframe_database.cc
          loop_verification.cc loop_detector.cc loop_evaluation.cc vocabulary_training.cc
          loop_benchmark.cc
  DEPS magist3r_frontend magist3r_alignment magist3r_geometry ${OpenCV_LIBS})
target_compile_definitions(magist3r_loop PRIVATE
  MAGIST3R_DEFAULT_VOCABULARY="${PROJECT_SOURCE_DIR}/data/orb_vocabulary.bin"
  MAGIST3R_DATA_FROM_BINDIR="${MAGIST3R_DATA_FROM_BINDIR}")
add_executable(loop_benchmark loop_benchmark_main.cc)
target_link_libraries(loop_benchmark PRIVATE magist3r_loop)
if(MAGIST3R_BUILD_TESTS)
  magist3r_library(loop_testing SOURCES testing_rooms.cc DEPS magist3r_loop magist3r_frontend magist3r_testing)
  magist3r_test(loop_test
    SOURCES vocabulary_test.cc keyframe_database_test.cc loop_verification_test.cc loop_evaluation_test.cc
    DEPS magist3r_loop magist3r_loop_testing magist3r_testing)
endif()
