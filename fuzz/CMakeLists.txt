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
# The network messages' decoding: the codec and the protocol's generated C++
# (protoc here too), against Debian's libprotobuf.
find_package(Protobuf REQUIRED)
find_program(FUZZ_PROTOC protoc REQUIRED)
set(_gen "${CMAKE_CURRENT_BINARY_DIR}/gen/magist3r/net")
file(MAKE_DIRECTORY "${_gen}")
add_custom_command(
  OUTPUT "${_gen}/magist3r.pb.cc" "${_gen}/magist3r.pb.h"
  COMMAND ${FUZZ_PROTOC} --proto_path=${SRC}/magist3r/net --cpp_out=${_gen} ${SRC}/magist3r/net/magist3r.proto
  DEPENDS ${SRC}/magist3r/net/magist3r.proto
  VERBATIM)
add_library(fuzz_proto STATIC "${_gen}/magist3r.pb.cc")
target_include_directories(fuzz_proto PUBLIC "${CMAKE_CURRENT_BINARY_DIR}/gen")
target_link_libraries(fuzz_proto PUBLIC protobuf::libprotobuf)
add_library(fuzz_codec STATIC ${SRC}/magist3r/net/codec.cc)
target_include_directories(fuzz_codec PUBLIC ${SRC})
target_link_libraries(fuzz_codec PUBLIC fuzz_proto fuzz_readers)
target_compile_options(fuzz_codec PUBLIC -fsanitize=fuzzer-no-link,address,undefined)
add_executable(fuzz_submit fuzz_submit.cc)
target_link_libraries(fuzz_submit PRIVATE fuzz_codec)
target_compile_options(fuzz_submit PRIVATE ${_flags})
target_link_options(fuzz_submit PRIVATE ${_flags})

foreach(name ply tum_trajectory safetensors camera_json)
  add_executable(fuzz_${name} fuzz_${name}.cc fuzz_util.h)
  target_link_libraries(fuzz_${name} PRIVATE fuzz_readers)
  target_compile_options(fuzz_${name} PRIVATE ${_flags})
  target_link_options(fuzz_${name} PRIVATE ${_flags})
endforeach()
