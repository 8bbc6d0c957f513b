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

find_program(CCACHE_PROGRAM ccache)
if(CCACHE_PROGRAM)
  set(CMAKE_CXX_COMPILER_LAUNCHER "${CCACHE_PROGRAM}")
  set(CMAKE_C_COMPILER_LAUNCHER "${CCACHE_PROGRAM}")
endif()

list(APPEND CMAKE_MODULE_PATH "${CMAKE_CURRENT_SOURCE_DIR}/cmake")
include(Magist3rHelpers)

find_package(Threads REQUIRED)
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(nlohmann_json 3 REQUIRED)
find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs videoio features2d calib3d)
# Imported targets are visible only below the folder that finds them, and the
# magist3r binary links every layer: find the shared ones here.
find_package(Open3D REQUIRED)
find_package(Ceres REQUIRED)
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
set(MAGIST3R_LAYERS util geometry io synthetic nn frontend alignment loop backend map eval exe)
foreach(layer IN LISTS MAGIST3R_LAYERS)
  if(EXISTS "${CMAKE_CURRENT_SOURCE_DIR}/src/magist3r/${layer}/CMakeLists.txt")
    add_subdirectory(src/magist3r/${layer})
  endif()
endforeach()

# End-to-end tests on generated scenes (synthetic -> pipeline -> eval).
if(MAGIST3R_BUILD_TESTS AND EXISTS "${CMAKE_CURRENT_SOURCE_DIR}/tests/e2e/CMakeLists.txt")
  add_subdirectory(tests/e2e)
endif()

# The project stands alone: no file refers to folders beside the checkout (scripts/check_standalone.sh).
if(MAGIST3R_BUILD_TESTS)
  add_test(NAME standalone_check COMMAND bash "${CMAKE_CURRENT_SOURCE_DIR}/scripts/check_standalone.sh")
endif()
