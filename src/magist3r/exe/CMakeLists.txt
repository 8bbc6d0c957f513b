if(MAGIST3R_NETWORKS_ONLY)
  # The network commands only (see the top-level CMakeLists.txt).
  add_executable(magist3r main.cc network_cli.cc cmd_vggt.cc cmd_salad.cc cmd_vggt_omega.cc cmd_magma.cc
                 cmd_parity.cc cmd_frontend_bench.cc)
  target_link_libraries(magist3r PRIVATE magist3r_util magist3r_geometry magist3r_io magist3r_nn CLI11::CLI11)
  target_compile_definitions(magist3r PRIVATE MAGIST3R_HAVE_VGGT)
  set_target_properties(magist3r PROPERTIES RUNTIME_OUTPUT_DIRECTORY "${PROJECT_BINARY_DIR}")
  return()
endif()
find_package(CLI11 REQUIRED)
# Every library the command line uses. Folders that exist are linked.
set(_magist3r_exe_deps magist3r_util magist3r_geometry)
foreach(lib store io viewer synthetic nn frontend alignment loop backend official map net eval training)
  if(TARGET magist3r_${lib})
    list(APPEND _magist3r_exe_deps magist3r_${lib})
  endif()
endforeach()
file(GLOB _magist3r_cmd_sources CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/cmd_*.cc")
set(_magist3r_exe_extra)
if(TARGET magist3r_nn)
  list(APPEND _magist3r_exe_extra magma_loop_predictor.cc)
endif()
add_executable(magist3r main.cc network_cli.cc run_support.cc live_view.cc magma_files.cc ${_magist3r_cmd_sources} ${_magist3r_exe_extra})
target_link_libraries(magist3r PRIVATE ${_magist3r_exe_deps} CLI11::CLI11 ${OpenCV_LIBS} PkgConfig::CPP_HTTPLIB)
set_target_properties(magist3r PROPERTIES RUNTIME_OUTPUT_DIRECTORY "${PROJECT_BINARY_DIR}")
if(TARGET magist3r_nn)
  target_compile_definitions(magist3r PRIVATE MAGIST3R_HAVE_VGGT)
endif()

# `cmake --install build --prefix P`: the binary and the data it loads by default.
install(TARGETS magist3r RUNTIME DESTINATION "${CMAKE_INSTALL_BINDIR}")
install(FILES "${PROJECT_SOURCE_DIR}/data/orb_vocabulary.bin" DESTINATION "${MAGIST3R_INSTALL_DATADIR}")
if(MAGIST3R_BUILD_TESTS)
  # Installs to a temporary prefix, moves it, and checks that the moved binary loads its data there.
  add_test(NAME install_test
    COMMAND bash "${PROJECT_SOURCE_DIR}/scripts/install_test.sh" "${PROJECT_BINARY_DIR}")
endif()

# Table-driven bad-input tests: the real binary on corrupted tiny scenes.
if(MAGIST3R_BUILD_TESTS)
  add_library(magist3r_cli_test_util STATIC cli_test_util.cc)
  target_include_directories(magist3r_cli_test_util PUBLIC "${PROJECT_SOURCE_DIR}/src")
  target_link_libraries(magist3r_cli_test_util PUBLIC GTest::gtest)
  target_compile_definitions(magist3r_cli_test_util PRIVATE MAGIST3R_BINARY="$<TARGET_FILE:magist3r>")
  foreach(t run_bad_input_test eval_bad_input_test cli_bad_input_test)
    magist3r_test(${t} SOURCES ${t}.cc DEPS magist3r_cli_test_util nlohmann_json::nlohmann_json)
    add_dependencies(${t} magist3r)
  endforeach()
  magist3r_test(net_cli_test SOURCES net_cli_test.cc DEPS magist3r_cli_test_util magist3r_store magist3r_net magist3r_io nlohmann_json::nlohmann_json)
  add_dependencies(net_cli_test magist3r)
  magist3r_test(viewer_browser_test SOURCES viewer_browser_test.cc
    DEPS magist3r_cli_test_util magist3r_io nlohmann_json::nlohmann_json ${OpenCV_LIBS})
  add_dependencies(viewer_browser_test magist3r)
  if(TARGET magist3r_nn)
    target_compile_definitions(cli_bad_input_test PRIVATE MAGIST3R_HAVE_VGGT)
  endif()
endif()

# The inter-agent loop merges on the same verified loops against ground truth
# (docs/benchmarks.md, "MAGMA training"); a tool, not a test.
if(TARGET magist3r_nn AND TARGET magist3r_testing)
  add_executable(merge_benchmark merge_benchmark.cc magma_loop_predictor.cc magma_files.cc)
  target_link_libraries(merge_benchmark PRIVATE ${_magist3r_exe_deps} magist3r_testing CLI11::CLI11 ${OpenCV_LIBS})
  set_target_properties(merge_benchmark PROPERTIES RUNTIME_OUTPUT_DIRECTORY "${PROJECT_BINARY_DIR}")
endif()
