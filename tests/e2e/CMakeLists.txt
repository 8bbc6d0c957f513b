
magist3r_test(e2e_single_agent_test SOURCES single_agent_test.cc
  DEPS magist3r_testing magist3r_map magist3r_eval)
magist3r_test(e2e_multi_agent_test SOURCES multi_agent_test.cc
  DEPS magist3r_testing magist3r_map magist3r_eval)
