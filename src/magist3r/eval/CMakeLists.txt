magist3r_library(eval
  SOURCES trajectory_eval.cc reconstruction_eval.cc gt_cloud.cc evaluate_run.cc report.cc loop_evaluation.cc
  DEPS magist3r_viewer magist3r_loop magist3r_io magist3r_geometry magist3r_util nlohmann_json::nlohmann_json)
magist3r_test(eval_test
  SOURCES trajectory_eval_test.cc reconstruction_eval_test.cc evaluate_run_test.cc loop_evaluation_test.cc
  DEPS magist3r_eval magist3r_testing)

# Kernel timings (docs/benchmarks.md, "Geometry and evaluation"); a tool, not a test.
add_executable(eval_benchmark eval_benchmark.cc)
target_link_libraries(eval_benchmark PRIVATE magist3r_eval)
