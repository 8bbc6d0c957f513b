cmake_minimum_required(VERSION 3.20)
project(magist3r VERSION 0.1.0 LANGUAGES CXX C)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(MAGIST3R_WITH_TORCH "Build the LibTorch networks (src/magist3r/nn)" ON)
option(MAGIST3R_BUILD_TESTS "Build the GoogleTest suites" ON)
# ThreadSanitizer build (scripts/tsan.sh): the map server, the agents'
# threads and the e2e runs are checked for data races.
option(MAGIST3R_TSAN "Build with -fsanitize=thread" OFF)
if(MAGIST3R_TSAN)
  add_compile_options(-fsanitize=thread -g -O1)
  add_link_options(-fsanitize=thread)
endif()

find_program(CCACHE_PROGRAM ccache)
if(CCACHE_PROGRAM)
  set(CMAKE_CXX_COMPILER_LAUNCHER "${CCACHE_PROGRAM}")
  set(CMAKE_C_COMPILER_LAUNCHER "${CCACHE_PROGRAM}")
endif()

list(APPEND CMAKE_MODULE_PATH "${CMAKE_CURRENT_SOURCE_DIR}/cmake")
include(Magist3rHelpers)

# Networks only (a GPU machine with a CUDA LibTorch and none of Debian's -dev
# packages; scripts/device_check.sh): util, geometry, the safetensors part of
# io, nn and a `magist3r` binary with the network commands (vggt, vggt-omega,
# salad, magma and their benchmarks, parity, frontend-bench). Needs LibTorch
# (-DCMAKE_PREFIX_PATH, e.g. from a Python wheel's torch.utils.cmake_prefix_path)
# and the header-only Eigen, nlohmann/json and CLI11: found on the system, or
# in MAGIST3R_HEADER_DEPS (a folder with eigen3/, nlohmann/ and CLI/ that
# scripts/pack_header_deps.sh fills from this machine; it travels with the
# tree). No tests (GoogleTest is not header-only): `magist3r parity` checks
# the ports on the device.
option(MAGIST3R_NETWORKS_ONLY "Build only the LibTorch networks and their commands" OFF)
set(MAGIST3R_HEADER_DEPS "" CACHE PATH "Folder with eigen3/, nlohmann/ and CLI/ headers (MAGIST3R_NETWORKS_ONLY)")
if(MAGIST3R_NETWORKS_ONLY)
  find_package(Threads REQUIRED)
  if(MAGIST3R_HEADER_DEPS)
    foreach(_h eigen3/Eigen/Core nlohmann/json.hpp CLI/CLI.hpp)
      if(NOT EXISTS "${MAGIST3R_HEADER_DEPS}/${_h}")
        message(FATAL_ERROR "MAGIST3R_HEADER_DEPS=${MAGIST3R_HEADER_DEPS} has no ${_h} (fill it with scripts/pack_header_deps.sh)")
      endif()
    endforeach()
    add_library(Eigen3::Eigen INTERFACE IMPORTED)
    set_target_properties(Eigen3::Eigen PROPERTIES INTERFACE_INCLUDE_DIRECTORIES "${MAGIST3R_HEADER_DEPS}/eigen3")
    add_library(nlohmann_json::nlohmann_json INTERFACE IMPORTED)
    set_target_properties(nlohmann_json::nlohmann_json PROPERTIES INTERFACE_INCLUDE_DIRECTORIES "${MAGIST3R_HEADER_DEPS}")
    add_library(CLI11::CLI11 INTERFACE IMPORTED)
    set_target_properties(CLI11::CLI11 PROPERTIES INTERFACE_INCLUDE_DIRECTORIES "${MAGIST3R_HEADER_DEPS}")
  else()
    find_package(Eigen3 3.3 REQUIRED NO_MODULE)
    find_package(nlohmann_json 3 REQUIRED)
    find_package(CLI11 REQUIRED)
  endif()
  set(MAGIST3R_WITH_TORCH ON)
  set(MAGIST3R_BUILD_TESTS OFF)
  add_compile_options(-Wall -Wextra -Wno-unused-parameter)
  add_compile_definitions(MAGIST3R_NETWORKS_ONLY)
  foreach(layer util geometry io nn exe)
    add_subdirectory(src/magist3r/${layer})
  endforeach()
  return()
endif()

find_package(Threads REQUIRED)
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(nlohmann_json 3 REQUIRED)
find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs videoio features2d calib3d)
# Imported targets are visible only below the folder that finds them, and the
# magist3r binary links every layer: find the shared ones here.
find_package(Open3D REQUIRED)
# FindSuiteSparse (run by find_package(Ceres)) would prefer ATLAS for BLAS too
# (see below): the generic libblas.so is the BLAS the system selects.
set(BLA_VENDOR Generic)
find_package(Ceres REQUIRED)
# Debian's Ceres::ceres lists the ATLAS libraries of the machine it was built
# on (libf77blas.so, libatlas.so) next to the generic libblas.so. Linked into a
# binary, libf77blas.so.3 wins the sgemm_ lookup over the libblas.so.3 that
# LibTorch and SuiteSparse use (OpenBLAS after scripts/setup.sh), so every
# torch matmul ran on ATLAS: SALAD took 2.1x the time of the same LibTorch
# from Python. Ceres needs only the reference BLAS/LAPACK interface, which the
# generic libblas.so / liblapack.so give: drop the ATLAS-specific ones.
if(TARGET Ceres::ceres)
  get_target_property(_ceres_libs Ceres::ceres INTERFACE_LINK_LIBRARIES)
  list(FILTER _ceres_libs EXCLUDE REGEX "/lib(f77blas|atlas|cblas)\\.so")
  set_target_properties(Ceres::ceres PROPERTIES INTERFACE_LINK_LIBRARIES "${_ceres_libs}")
endif()
# Agents over the network (src/magist3r/net) and the durable map (store).
find_package(Protobuf REQUIRED)
find_package(gRPC CONFIG REQUIRED)
find_package(SQLite3 REQUIRED)
# The viewer's HTTP server (Debian's libcpp-httplib-dev: a compiled library, not header-only).
find_package(PkgConfig REQUIRED)
pkg_check_modules(CPP_HTTPLIB REQUIRED IMPORTED_TARGET cpp-httplib)
find_program(MAGIST3R_PROTOC protoc REQUIRED)
find_program(MAGIST3R_GRPC_CPP_PLUGIN grpc_cpp_plugin REQUIRED)
if(MAGIST3R_BUILD_TESTS)
  find_package(GTest REQUIRED)
  include(GoogleTest)
  enable_testing()
endif()

add_compile_options(-Wall -Wextra -Wno-unused-parameter)

# Install layout (`cmake --install build --prefix P`): P/bin/magist3r and its data in
# P/share/magist3r. The binary finds its data relative to its own folder first
# (MAGIST3R_DATA_FROM_BINDIR, so an installed tree can move), then in this source tree.
include(GNUInstallDirs)
set(MAGIST3R_INSTALL_DATADIR "${CMAKE_INSTALL_DATADIR}/magist3r")
if(IS_ABSOLUTE "${MAGIST3R_INSTALL_DATADIR}")
  set(MAGIST3R_DATA_FROM_BINDIR "${MAGIST3R_INSTALL_DATADIR}")
else()
  file(RELATIVE_PATH MAGIST3R_DATA_FROM_BINDIR "/prefix/${CMAKE_INSTALL_BINDIR}" "/prefix/${MAGIST3R_INSTALL_DATADIR}")
endif()

# One library per folder; lower layers never include higher ones. A folder is
# added once it has a CMakeLists.txt, in dependency order.
set(MAGIST3R_LAYERS util store geometry io viewer synthetic nn frontend alignment loop backend official map net eval testing training exe)
foreach(layer IN LISTS MAGIST3R_LAYERS)
  if(EXISTS "${CMAKE_CURRENT_SOURCE_DIR}/src/magist3r/${layer}/CMakeLists.txt")
    add_subdirectory(src/magist3r/${layer})
  endif()
endforeach()

# End-to-end tests on generated scenes (synthetic -> pipeline -> eval).
if(MAGIST3R_BUILD_TESTS AND EXISTS "${CMAKE_CURRENT_SOURCE_DIR}/tests/e2e/CMakeLists.txt")
  add_subdirectory(tests/e2e)
endif()

# The networks-only mode (scripts/device_check.sh on a GPU machine) configures
# on its own and its non-torch libraries build without OpenCV and the rest
# (the networks themselves are the main build's; the full mode is checked by
# `scripts/device_check.sh --cpu`, docs/benchmarks.md).
if(MAGIST3R_BUILD_TESTS)
  add_test(NAME networks_only_configure
    COMMAND sh -c "rm -rf networks_only && cmake -S ${CMAKE_CURRENT_SOURCE_DIR} -B networks_only -DMAGIST3R_NETWORKS_ONLY=ON -DCMAKE_BUILD_TYPE=Release >networks_only.log 2>&1 && cmake --build networks_only --target magist3r_io >>networks_only.log 2>&1 && ! grep -qi opencv networks_only/CMakeCache.txt || { cat networks_only.log; exit 1; }"
    WORKING_DIRECTORY "${CMAKE_BINARY_DIR}")
  set_tests_properties(networks_only_configure PROPERTIES TIMEOUT 600)
endif()

# The project stands alone: no file refers to folders beside the checkout (scripts/check_standalone.sh).
if(MAGIST3R_BUILD_TESTS)
  add_test(NAME standalone_check COMMAND bash "${CMAKE_CURRENT_SOURCE_DIR}/scripts/check_standalone.sh")
endif()

# libFuzzer targets for the file readers (fuzz/), built with clang as a
# separate project when clang's -fsanitize=fuzzer works here; each runs for a
# bounded time over its committed corpus as part of CTest.
option(MAGIST3R_FUZZ "Build the clang libFuzzer targets of fuzz/ when clang can" ON)
if(MAGIST3R_FUZZ AND MAGIST3R_BUILD_TESTS)
  find_program(MAGIST3R_CLANGXX NAMES clang++ clang++-16 clang++-15 clang++-14)
  set(_fuzz_ok FALSE)
  if(MAGIST3R_CLANGXX)
    set(_probe "${CMAKE_BINARY_DIR}/fuzz_probe")
    file(WRITE "${_probe}/probe.cc"
         "#include <cstddef>\n#include <cstdint>\nextern \"C\" int LLVMFuzzerTestOneInput(const uint8_t*, size_t) { return 0; }\n")
    execute_process(COMMAND "${MAGIST3R_CLANGXX}" -fsanitize=fuzzer,address,undefined "${_probe}/probe.cc"
                            -o "${_probe}/probe"
                    RESULT_VARIABLE _fuzz_rc OUTPUT_QUIET ERROR_QUIET)
    if(_fuzz_rc EQUAL 0)
      set(_fuzz_ok TRUE)
    endif()
  endif()
  if(_fuzz_ok)
    message(STATUS "libFuzzer targets: ${MAGIST3R_CLANGXX}")
    include(ExternalProject)
    ExternalProject_Add(magist3r_fuzzers
      SOURCE_DIR "${CMAKE_CURRENT_SOURCE_DIR}/fuzz"
      BINARY_DIR "${CMAKE_BINARY_DIR}/fuzz"
      CMAKE_ARGS -DCMAKE_CXX_COMPILER=${MAGIST3R_CLANGXX} -DCMAKE_BUILD_TYPE=RelWithDebInfo
                 -DCMAKE_CXX_COMPILER_LAUNCHER=${CCACHE_PROGRAM}
      BUILD_ALWAYS ON
      INSTALL_COMMAND "")
    foreach(name ply tum_trajectory safetensors camera_json submit)
      # New inputs go to a scratch folder (the first one), never into the
      # committed corpus; 3 s each.
      add_test(NAME fuzz_${name}
               COMMAND sh -c "rm -rf new_${name} && mkdir -p new_${name} && exec ./fuzz_${name} -max_total_time=3 -rss_limit_mb=2048 -timeout=20 -print_final_stats=1 new_${name} ${CMAKE_CURRENT_SOURCE_DIR}/fuzz/corpus/${name}"
               WORKING_DIRECTORY "${CMAKE_BINARY_DIR}/fuzz")
      set_tests_properties(fuzz_${name} PROPERTIES LABELS fuzz TIMEOUT 120)
    endforeach()
  else()
    message(STATUS "libFuzzer targets: off (no clang++ with -fsanitize=fuzzer)")
  endif()
endif()
