servobench_add_test(server scenario LIBS servobench::server)
target_compile_definitions(server_scenario_test PRIVATE SERVOBENCH_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
servobench_add_test(server metrics LIBS servobench::server)
servobench_add_test(server outputs LIBS servobench::server)
servobench_add_test(server text_file LIBS servobench::server)
servobench_add_test(server episode TSAN LIBS servobench::server)
servobench_add_test(server result_store TSAN LIBS servobench::server)
servobench_add_test(server protocol LIBS servobench::server)
servobench_add_test(server montecarlo LIBS servobench::server)
servobench_add_test(server mc_stats LIBS servobench::server)
servobench_add_test(server mc_runner TSAN LIBS servobench::server)
# Not in the sanitizer tree: OpenMPI's allocator hooks and LeakSanitizer do
# not mix, and the MPI code path is the same as the Release one.
if(TARGET servobench-mc AND MPIEXEC_EXECUTABLE AND NOT SERVOBENCH_SANITIZE)
  # Two ranks on this machine (CI runs as root: --allow-run-as-root --oversubscribe in the test).
  servobench_add_test(server mc_mpi LIBS servobench::server)
  target_compile_definitions(server_mc_mpi_test PRIVATE SERVOBENCH_MPIEXEC="${MPIEXEC_EXECUTABLE}"
                             SERVOBENCH_MC_EXECUTABLE="$<TARGET_FILE:servobench-mc>" SERVOBENCH_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  add_dependencies(server_mc_mpi_test servobench-mc)
  # OpenMPI's own allocations are not ours to leak-check.
endif()
# End to end over loopback: raw sockets (Asio) against a Service on a free port.
find_package(Boost 1.74 REQUIRED COMPONENTS system)
servobench_add_test(server service TSAN LIBS servobench::server Boost::system)
servobench_add_test(server service_load TSAN LIBS servobench::server Boost::system)
# Fault injection (issue 8): misbehaving clients in-process; kill -9 and an
# unwritable data dir against the servobench-server executable.
servobench_add_test(server service_fault TSAN LIBS servobench::server Boost::system)
target_compile_definitions(server_service_fault_test PRIVATE SERVOBENCH_SERVER_EXECUTABLE="$<TARGET_FILE:servobench-server>")
add_dependencies(server_service_fault_test servobench-server)
# Tests that load the shipped scenarios find them here.
foreach(t server_scenario_test server_episode_test server_service_test server_service_fault_test server_montecarlo_test server_mc_runner_test)
  target_compile_definitions(${t} PRIVATE SERVOBENCH_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
endforeach()
# Issue 7 end to end: excitation flight -> identification (estimation/) -> paper_real with the model.
servobench_add_test(server identified_closed_loop LIBS servobench::server servobench::estimation)
target_compile_definitions(server_identified_closed_loop_test PRIVATE SERVOBENCH_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
