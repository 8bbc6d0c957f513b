magist3r_library(loop
  SOURCES orb_features.cc orb_vocabulary.cc global_descriptor.cc keyframe_database.cc
          loop_verification.cc loop_detector.cc vocabulary_training.cc
  DEPS magist3r_frontend magist3r_alignment magist3r_geometry ${OpenCV_LIBS})
# The SALAD descriptor where the networks are built (nn/ holds the torch side).
if(TARGET magist3r_nn)
  target_sources(magist3r_loop PRIVATE salad_descriptor.cc)
  target_link_libraries(magist3r_loop PUBLIC magist3r_nn)
  target_compile_definitions(magist3r_loop PRIVATE MAGIST3R_HAVE_SALAD)
endif()
target_compile_definitions(magist3r_loop PRIVATE
  MAGIST3R_DEFAULT_VOCABULARY="${PROJECT_SOURCE_DIR}/data/orb_vocabulary.bin"
  MAGIST3R_DATA_FROM_BINDIR="${MAGIST3R_DATA_FROM_BINDIR}")
# Hamming distances (descriptor matching, vocabulary words) are this
# library's hot loop: on x86-64 the POPCNT instruction (every x86-64 CPU since
# 2008-2009, the x86-64-v2 level) instead of libgcc's __popcountdi2 call,
# which took a fifth of the map server's time (docs/benchmarks.md, "Map server
# at scale"). Other architectures keep the compiler's default.
include(CheckCXXCompilerFlag)
if(CMAKE_SYSTEM_PROCESSOR MATCHES "x86_64|AMD64|amd64")
  check_cxx_compiler_flag(-mpopcnt MAGIST3R_HAVE_MPOPCNT)
  if(MAGIST3R_HAVE_MPOPCNT)
    target_compile_options(magist3r_loop PRIVATE -mpopcnt)
  endif()
endif()
# Recall and precision of loop detection on a dataset (docs/benchmarks.md);
# a tool outside the library, not a test.
add_executable(loop_benchmark loop_benchmark_main.cc loop_benchmark.cc)
target_link_libraries(loop_benchmark PRIVATE magist3r_loop magist3r_eval)
magist3r_test(loop_test
  SOURCES vocabulary_test.cc keyframe_database_test.cc loop_verification_test.cc
  DEPS magist3r_loop magist3r_testing)
if(TARGET magist3r_nn)
  magist3r_test(salad_descriptor_test SOURCES salad_descriptor_test.cc DEPS magist3r_loop)
endif()
