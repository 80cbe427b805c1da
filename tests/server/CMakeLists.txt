servobench_add_test(server scenario LIBS servobench::server)
servobench_add_test(server metrics LIBS servobench::server)
servobench_add_test(server outputs LIBS servobench::server)
servobench_add_test(server episode LIBS servobench::server)
servobench_add_test(server result_store LIBS servobench::server)
servobench_add_test(server protocol LIBS servobench::server)
# End to end over loopback: raw sockets (Asio) against a Service on a free port.
find_package(Boost 1.74 REQUIRED COMPONENTS system)
servobench_add_test(server service LIBS servobench::server Boost::system)
servobench_add_test(server service_load LIBS servobench::server Boost::system)
# Tests that load the shipped scenarios find them here.
foreach(t server_scenario_test server_episode_test server_service_test)
  target_compile_definitions(${t} PRIVATE SERVOBENCH_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
endforeach()
