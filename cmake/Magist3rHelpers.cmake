# magist3r_library(NAME SOURCES ... DEPS ...): a static library magist3r_NAME
# whose include root is src/ (so headers are included as "magist3r/foo/bar.h").
function(magist3r_library name)
  cmake_parse_arguments(ARG "" "" "SOURCES;DEPS" ${ARGN})
  add_library(magist3r_${name} STATIC ${ARG_SOURCES})
  target_include_directories(magist3r_${name} PUBLIC "${PROJECT_SOURCE_DIR}/src")
  target_link_libraries(magist3r_${name} PUBLIC ${ARG_DEPS})
  set_target_properties(magist3r_${name} PROPERTIES POSITION_INDEPENDENT_CODE ON)
endfunction()

# magist3r_test(NAME SOURCES ... DEPS ...): a GoogleTest binary registered with
# CTest (tests are discovered when CTest runs, not at build time).
function(magist3r_test name)
  if(NOT MAGIST3R_BUILD_TESTS)
    return()
  endif()
  cmake_parse_arguments(ARG "" "" "SOURCES;DEPS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE ${ARG_DEPS} GTest::gtest GTest::gmock GTest::gtest_main)
  target_compile_definitions(${name} PRIVATE
    MAGIST3R_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  # Listing the tests loads every shared library (LibTorch, Open3D): more than the default 5 s
  # on a loaded machine.
  gtest_discover_tests(${name} DISCOVERY_MODE PRE_TEST DISCOVERY_TIMEOUT 120
    WORKING_DIRECTORY "${CMAKE_CURRENT_BINARY_DIR}"
    PROPERTIES ENVIRONMENT "MAGIST3R_SOURCE_DIR=${PROJECT_SOURCE_DIR}")
endfunction()
