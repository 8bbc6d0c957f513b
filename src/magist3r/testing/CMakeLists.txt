# The one test-support library: scenes and graphs the tests and benchmarks
# build on. The real generator (synthetic/) through scene_fixture for
# end-to-end tests; two small scenes where a test needs thousands of frames
# per second rather than a rendered apartment (testing_scene: a textured box
# room rendered analytically; testing_rooms: a few box rooms with look-alike
# pairs for loop tests); synthetic pose graphs for the back end; and a TCP
# proxy that delays and cuts (tcp_proxy: link faults for the network tests);
# box-room agents' submap messages (agent_messages: the scale benchmarks). Built
# always: the benchmarks use it too.
magist3r_library(testing
  SOURCES testing_scene.cc testing_rooms.cc synthetic_pose_graph.cc scene_fixture.cc tcp_proxy.cc dataset_fixtures.cc
          agent_messages.cc
  DEPS magist3r_map magist3r_synthetic magist3r_frontend magist3r_loop magist3r_backend magist3r_eval magist3r_io
       magist3r_geometry)
