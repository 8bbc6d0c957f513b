# libFuzzer targets for the file readers, built with clang (-fsanitize=fuzzer)
# as a separate small project: the main build stays GCC. The main
# CMakeLists.txt adds this with ExternalProject when clang's libFuzzer works,
# and registers a bounded run of each target (over fuzz/corpus/<name>) with
# CTest.
cmake_minimum_required(VERSION 3.20)
project(magist3r_fuzz LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE RelWithDebInfo)
endif()
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(nlohmann_json 3 REQUIRED)

set(SRC "${CMAKE_CURRENT_SOURCE_DIR}/../src")
set(_flags -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=undefined)
# The readers and what they use; nothing of OpenCV, Open3D or LibTorch.
add_library(fuzz_readers STATIC
  ${SRC}/magist3r/util/check.cc
  ${SRC}/magist3r/util/strings.cc
  ${SRC}/magist3r/geometry/camera.cc
  ${SRC}/magist3r/io/file_utils.cc
  ${SRC}/magist3r/io/ply.cc
  ${SRC}/magist3r/io/trajectory.cc
  ${SRC}/magist3r/io/safetensors.cc
  ${SRC}/magist3r/io/camera_json.cc)
target_include_directories(fuzz_readers PUBLIC ${SRC})
target_link_libraries(fuzz_readers PUBLIC Eigen3::Eigen nlohmann_json::nlohmann_json)
# Instrumented for coverage, but without libFuzzer's main.
target_compile_options(fuzz_readers PUBLIC -fsanitize=fuzzer-no-link,address,undefined)
foreach(name ply tum_trajectory safetensors camera_json)
  add_executable(fuzz_${name} fuzz_${name}.cc fuzz_util.h)
  target_link_libraries(fuzz_${name} PRIVATE fuzz_readers)
  target_compile_options(fuzz_${name} PRIVATE ${_flags})
  target_link_options(fuzz_${name} PRIVATE ${_flags})
endforeach()
