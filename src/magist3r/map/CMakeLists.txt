magist3r_library(map
  SOURCES agent_map.cc agent_pipeline.cc map_server.cc reconstruction.cc loop_merger.cc
          points_merger.cc ricp_merger.cc joint_merger.cc magma_merger.cc component_linker.cc link_validator.cc
          submap_scheduler.cc messages.cc
  DEPS magist3r_alignment magist3r_frontend magist3r_loop magist3r_backend magist3r_official magist3r_io
       nlohmann_json::nlohmann_json)
magist3r_test(map_test SOURCES agent_pipeline_test.cc map_server_test.cc component_linker_test.cc
  submap_scheduler_test.cc
  DEPS magist3r_map magist3r_testing)

# The map server at scale (docs/benchmarks.md, "Map server at scale"); a tool, not a test.
add_executable(map_server_benchmark map_server_benchmark.cc)
target_link_libraries(map_server_benchmark PRIVATE magist3r_map magist3r_testing)
