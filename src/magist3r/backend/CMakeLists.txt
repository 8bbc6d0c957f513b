magist3r_library(backend
  SOURCES pose_graph.cc pose_graph_optimizer.cc sim3_edge_cost.cc sim3_manifold.cc
  DEPS magist3r_geometry Ceres::ceres)
magist3r_test(backend_test
  SOURCES sim3_manifold_test.cc pose_graph_test.cc
  DEPS magist3r_backend magist3r_testing)

# Solve time against graph size (docs/benchmarks.md, "Pose graph"); a tool,
# not a test.
add_executable(pose_graph_benchmark pose_graph_benchmark.cc)
target_link_libraries(pose_graph_benchmark PRIVATE magist3r_backend magist3r_testing)
