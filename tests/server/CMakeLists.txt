servobench_add_test(server scenario LIBS servobench::server)
servobench_add_test(server metrics LIBS servobench::server)
servobench_add_test(server outputs LIBS servobench::server)
servobench_add_test(server episode LIBS servobench::server)
# Tests that load the shipped scenarios find them here.
foreach(t server_scenario_test server_episode_test)
  target_compile_definitions(${t} PRIVATE SERVOBENCH_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
endforeach()
servobench_add_test(server result_store LIBS servobench::server)
