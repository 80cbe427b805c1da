# The CLI's commands, in-process (servobench::client) and through the binary.
# The link graph on the binary: `servobench` has no SQLite and no service code (readelf, nm).
add_test(NAME CliLinkGraph COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/link_graph_test.sh $<TARGET_FILE:servobench>)
servobench_add_test(client mpc_bench LIBS servobench::client servobench_test_support)
# `bench mpc --controller ibvs_ltv_mpc`: every solve against tests/data/ltv_mpc_bench_ipopt.csv, a live Ipopt sample.
servobench_add_test(client ltv_mpc_bench LIBS servobench::client servobench_test_support)
# `servobench log info|messages|params|export` on the real PX4 logs of tests/data/px4-ulog and on
# synthetic ones (the test ULog writer).
servobench_add_test(client log_command LIBS servobench::client)
target_include_directories(client_log_command_test PRIVATE ${PROJECT_SOURCE_DIR}/tests/estimation)  # ulog_writer.h
if(TARGET servobench::engine)
  # `servobench identify`; the simulated logs come from tests/estimation/simulated_flight.h.
  find_package(yaml-cpp REQUIRED)
  servobench_add_test(client identify_command LIBS servobench::client yaml-cpp)
  target_include_directories(client_identify_command_test PRIVATE ${PROJECT_SOURCE_DIR}/tests/estimation)
  servobench_add_test(client remote E2E LIBS servobench::client servobench::service)
  # `servobench suite`: in-process against `run` / `mc` (tests/data/suite/), and against a loopback server.
  # `servobench mc` progress lines: runs of trials x variants.
  servobench_add_test(client mc_progress LIBS servobench::client)
  servobench_add_test(client suite_command LIBS servobench::client)
  servobench_plugin_host(client_suite_command_test)   # --plugin: the example plugin ibvs_pd
  add_dependencies(client_suite_command_test servobench_ibvs_pd)
  servobench_add_test(client suite_remote E2E LIBS servobench::client servobench::service)
  # `servobench fly`: remote controllers driven from the client, in lockstep with an in-process server.
  servobench_add_test(client fly E2E LIBS servobench::client servobench::service)
  # The bad-input catalogue (tests/bad_inputs/): through the servobench binary and a loopback Service.
  find_package(Boost 1.74 REQUIRED COMPONENTS system)
  servobench_add_test(client bad_inputs E2E LIBS servobench::service servobench::estimation Boost::system)
  # Cases with `plugin:` run servobench-server with the example plugin (README there).
  add_dependencies(client_bad_inputs_test servobench servobench-server servobench_ibvs_pd)
endif()
