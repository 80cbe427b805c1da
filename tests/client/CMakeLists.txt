if(TARGET servobench_test_support)
  servobench_add_test(client mpc_bench LIBS servobench::client servobench_test_support)
endif()
if(TARGET servobench::server)
  servobench_add_test(client remote LIBS servobench::client)
  target_compile_definitions(client_remote_test PRIVATE SERVOBENCH_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
endif()
# The bad-input catalogue (tests/bad_inputs/): through the servobench binary and a loopback Service.
if(TARGET servobench::server)
  find_package(Boost 1.74 REQUIRED COMPONENTS system)
  servobench_add_test(client bad_inputs LIBS servobench::server Boost::system)
  target_compile_definitions(client_bad_inputs_test PRIVATE SERVOBENCH_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
                             SERVOBENCH_CLI="$<TARGET_FILE:servobench>")
  add_dependencies(client_bad_inputs_test servobench)
  if(EXISTS ${PROJECT_SOURCE_DIR}/estimation/src/flight_log.cc)
    target_link_libraries(client_bad_inputs_test PRIVATE servobench::estimation)
    target_compile_definitions(client_bad_inputs_test PRIVATE SERVOBENCH_HAVE_FLIGHT_LOG=1)
  endif()
  if(EXISTS ${PROJECT_SOURCE_DIR}/estimation/src/ulog.cc)
    target_link_libraries(client_bad_inputs_test PRIVATE servobench::estimation)
    target_compile_definitions(client_bad_inputs_test PRIVATE SERVOBENCH_HAVE_ULOG=1)
  endif()
endif()

# `servobench identify` (issue 7); the simulated logs come from tests/estimation/simulated_flight.h.
find_package(yaml-cpp REQUIRED)
servobench_add_test(client identify_command LIBS servobench::client yaml-cpp)
target_include_directories(client_identify_command_test PRIVATE ${PROJECT_SOURCE_DIR}/tests/estimation)
if(TARGET servobench::server)
  target_compile_definitions(client_identify_command_test PRIVATE SERVOBENCH_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
endif()

# `servobench log info|messages|export` (issue 7); the real logs are in ../shared/data/px4-ulog.
servobench_add_test(client log_command LIBS servobench::client)
target_compile_definitions(client_log_command_test PRIVATE
  SERVOBENCH_PX4_ULOG_DIR="${PROJECT_SOURCE_DIR}/../shared/data/px4-ulog")
