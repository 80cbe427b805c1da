# servobench::client: the commands behind the `servobench` CLI (testable
# without a process). Links scenario, engine, report, protocol and
# estimation, never server/service: `servobench run` has no SQLite in it.
# With the episode runner it links server/plugin too (`--plugin LIB.so`).
find_package(CLI11 REQUIRED)
find_package(nlohmann_json 3.10 REQUIRED)
find_package(yaml-cpp REQUIRED)

add_library(servobench_client
  src/mpc_bench.cc
  src/ltv_mpc_bench.cc      # `bench mpc --controller ibvs_ltv_mpc`
  src/identify_command.cc   # identification (estimation/), model file as YAML
  src/log_command.cc        # PX4 ULog info/messages/export; the mapping YAML is read here
  src/log_params.cc)        # `log params`: pyulog's ulog_params
add_library(servobench::client ALIAS servobench_client)
target_include_directories(servobench_client PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)
target_link_libraries(servobench_client PUBLIC servobench::controllers servobench::estimation nlohmann_json::nlohmann_json
                                         PRIVATE yaml-cpp)
if(TARGET servobench::engine)
  # `run`, `mc`, `bench run` and the remote commands need the episode runner (built with physics).
  find_package(Boost 1.74 REQUIRED COMPONENTS system)
  target_sources(servobench_client PRIVATE src/run_command.cc src/mc_command.cc src/plugins.cc src/console.cc
                                           src/remote_connection.cc src/remote_submit.cc  # the service commands
                                           src/remote_jobs.cc src/results_command.cc
                                           src/suite_command.cc   # `suite`: run + mc + remote per controller
                                           src/fly.cc)            # `fly`: registry controllers driven in lockstep
  target_link_libraries(servobench_client PUBLIC servobench::scenario servobench::engine servobench::report
                                                 servobench::protocol servobench::lockstep
                                          PRIVATE servobench::plugin Boost::system)
  target_compile_definitions(servobench_client PUBLIC SERVOBENCH_HAVE_SERVER=1)
endif()

add_executable(servobench src/main.cc src/cli_bench.cc src/cli_logs.cc src/cli_scenario.cc src/cli_service.cc)
target_link_libraries(servobench PRIVATE servobench::client CLI11::CLI11 nlohmann_json::nlohmann_json)
if(TARGET servobench::plugin)
  servobench_plugin_host(servobench)   # --plugin LIB.so
endif()
