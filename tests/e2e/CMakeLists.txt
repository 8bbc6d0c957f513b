add_library(magist3r_e2e_fixture STATIC scene_fixture.cc)
target_include_directories(magist3r_e2e_fixture PUBLIC "${PROJECT_SOURCE_DIR}")
target_link_libraries(magist3r_e2e_fixture PUBLIC magist3r_synthetic)

magist3r_test(e2e_single_agent_test SOURCES single_agent_test.cc
  DEPS magist3r_e2e_fixture magist3r_map magist3r_eval)
magist3r_test(e2e_multi_agent_test SOURCES multi_agent_test.cc
  DEPS magist3r_e2e_fixture magist3r_map magist3r_eval)
