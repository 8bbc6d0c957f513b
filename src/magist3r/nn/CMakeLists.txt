# LibTorch networks. The only folder that includes torch headers; the public
# API (vggt/vggt_runner.h, vggt/vggt_config.h, vggt/preprocess.h,
# salad/salad_runner.h, salad/salad_config.h, salad/salad_weights.h,
# vggt_omega/vggt_omega_runner.h, vggt_omega/vggt_omega_config.h,
# vggt_omega/vggt_omega_preprocess.h, magma/magma_runner.h, magma/magma_config.h, magma/magma_backbones.h,
# config_json.h) is torch-free,
# so torch is linked privately.
if(NOT MAGIST3R_WITH_TORCH)
  return()
endif()
# Debian's libtorch-dev: /usr/lib/x86_64-linux-gnu/cmake/Torch/TorchConfig.cmake
find_package(Torch REQUIRED)

magist3r_library(nn
  SOURCES
    torch_runtime.cc
    device_stats.cc
    parity.cc
    data_parallel.cc
    config_json.cc
    vggt/vggt_config.cc
    vggt/layers.cc
    vggt/dinov2.cc
    vggt/aggregator.cc
    vggt/camera_head.cc
    vggt/dpt_head.cc
    vggt/vggt_model.cc
    vggt/weights.cc
    vggt/preprocess.cc
    vggt/vggt_runner.cc
    salad/salad_config.cc
    salad/salad_weights.cc
    salad/salad_model.cc
    salad/salad_runner.cc
    vggt_omega/vggt_omega_config.cc
    vggt_omega/vggt_omega_model.cc
    vggt_omega/vggt_omega_preprocess.cc
    vggt_omega/vggt_omega_runner.cc
    magma/magma_config.cc
    magma/magma_model.cc
    magma/magma_runner.cc
    magma/magma_backbones.cc
    magma/backbone_tails.cc
    magma/magma_trainer.cc
  DEPS magist3r_util magist3r_geometry magist3r_io nlohmann_json::nlohmann_json Eigen3::Eigen)
target_link_libraries(magist3r_nn PRIVATE ${TORCH_LIBRARIES})
# A LibTorch built with CUDA (a Python wheel's, for example): the GPU memory
# counters and device synchronisation of the benchmarks (nn/device_stats.cc).
if(TORCH_CUDA_LIBRARIES)
  message(STATUS "magist3r: LibTorch with CUDA")
  set_property(SOURCE device_stats.cc APPEND PROPERTY COMPILE_DEFINITIONS MAGIST3R_TORCH_CUDA)
endif()
# Data-parallel training: c10d's ProcessGroupGloo (in Debian's libtorch)
# includes the Gloo headers of libgloo-dev; without them it is compiled out.
find_path(GLOO_INCLUDE_DIR gloo/context.h)
find_library(GLOO_LIBRARY gloo)
if(GLOO_INCLUDE_DIR AND GLOO_LIBRARY)
  message(STATUS "magist3r: data-parallel training with c10d Gloo (${GLOO_LIBRARY})")
  set_source_files_properties(data_parallel.cc PROPERTIES COMPILE_DEFINITIONS "USE_C10D_GLOO;MAGIST3R_HAVE_GLOO"
                            SKIP_PRECOMPILE_HEADERS ON)
  target_link_libraries(magist3r_nn PRIVATE ${GLOO_LIBRARY})
else()
  message(STATUS "magist3r: no libgloo-dev: data-parallel training compiled out")
endif()
# torch/torch.h is most of the compile time: one precompiled header for the folder.
target_precompile_headers(magist3r_nn PRIVATE <torch/torch.h>)

magist3r_test(vggt_test
  SOURCES
    vggt/vggt_config_test.cc
    vggt/vggt_structure_test.cc
    vggt/vggt_parity_test.cc
    vggt/preprocess_test.cc
    vggt/vggt_runner_test.cc
  DEPS magist3r_nn ${TORCH_LIBRARIES} ${OpenCV_LIBS})
if(TARGET vggt_test)
  target_precompile_headers(vggt_test PRIVATE <torch/torch.h>)
endif()

magist3r_test(salad_test
  SOURCES
    salad/salad_config_test.cc
    salad/salad_parity_test.cc
  DEPS magist3r_nn ${TORCH_LIBRARIES})
if(TARGET salad_test)
  target_precompile_headers(salad_test PRIVATE <torch/torch.h>)
endif()

magist3r_test(vggt_omega_test
  SOURCES
    vggt_omega/vggt_omega_config_test.cc
    vggt_omega/vggt_omega_test.cc
    vggt_omega/vggt_omega_preprocess_test.cc
  DEPS magist3r_nn ${TORCH_LIBRARIES} ${OpenCV_LIBS})
if(TARGET vggt_omega_test)
  target_precompile_headers(vggt_omega_test PRIVATE <torch/torch.h>)
endif()

magist3r_test(magma_test
  SOURCES magma/magma_test.cc magma/magma_trainer_test.cc
  DEPS magist3r_nn ${TORCH_LIBRARIES})
if(TARGET magma_test)
  target_precompile_headers(magma_test PRIVATE <torch/torch.h>)
endif()

# `magist3r vggt` (exe/cmd_vggt.cc) on the dev vectors, without the rest of
# the binary (exe/CMakeLists.txt globs cmd_*.cc into the magist3r binary).
find_package(CLI11 REQUIRED)
magist3r_test(vggt_cli_test
  SOURCES ../exe/vggt_cli_test.cc ../exe/cmd_vggt.cc ../exe/network_cli.cc
  DEPS magist3r_nn CLI11::CLI11)
if(TARGET vggt_cli_test)
  # cmd_vggt.cc holds the real commands only where the networks are built.
  target_compile_definitions(vggt_cli_test PRIVATE MAGIST3R_HAVE_VGGT)
endif()

# The GPU check's commands on the CPU: `magist3r parity`, the benchmarks'
# --json records, `magist3r frontend-bench` (exe/device_cli_test.cc).
magist3r_test(device_cli_test
  SOURCES ../exe/device_cli_test.cc ../exe/cmd_parity.cc ../exe/cmd_frontend_bench.cc ../exe/cmd_vggt.cc
          ../exe/cmd_salad.cc ../exe/network_cli.cc
  DEPS magist3r_nn CLI11::CLI11)
if(TARGET device_cli_test)
  target_compile_definitions(device_cli_test PRIVATE MAGIST3R_HAVE_VGGT)
endif()

# `magist3r salad` (exe/cmd_salad.cc) on the dev vectors.
magist3r_test(salad_cli_test
  SOURCES ../exe/salad_cli_test.cc ../exe/cmd_salad.cc ../exe/network_cli.cc
  DEPS magist3r_nn CLI11::CLI11)
if(TARGET salad_cli_test)
  target_compile_definitions(salad_cli_test PRIVATE MAGIST3R_HAVE_VGGT)
endif()

# `magist3r vggt-omega` (exe/cmd_vggt_omega.cc) on the dev vectors.
magist3r_test(vggt_omega_cli_test
  SOURCES ../exe/vggt_omega_cli_test.cc ../exe/cmd_vggt_omega.cc ../exe/network_cli.cc
  DEPS magist3r_nn CLI11::CLI11 ${OpenCV_LIBS})
if(TARGET vggt_omega_cli_test)
  target_compile_definitions(vggt_omega_cli_test PRIVATE MAGIST3R_HAVE_VGGT)
endif()

# `magist3r magma` (exe/cmd_magma.cc) on the dev vectors.
magist3r_test(magma_cli_test
  SOURCES ../exe/magma_cli_test.cc ../exe/cmd_magma.cc ../exe/network_cli.cc
  DEPS magist3r_nn CLI11::CLI11)
if(TARGET magma_cli_test)
  target_compile_definitions(magma_cli_test PRIVATE MAGIST3R_HAVE_VGGT)
endif()
