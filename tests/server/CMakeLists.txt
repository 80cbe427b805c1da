# One test unit per server part; each links only the part it tests.
servobench_add_test(server scenario LIBS servobench::scenario)
servobench_add_test(server scenario_belief LIBS servobench::scenario)
servobench_add_test(server scenario_geometry LIBS servobench::scenario)
servobench_add_test(server text_file LIBS servobench::scenario)
# The field tables: loader messages and scenarios/README.md, docs/suite.md come from them.
servobench_add_test(server schema LIBS servobench::scenario)
servobench_add_test(server montecarlo LIBS servobench::scenario)
# `servobench suite`: --controller on the scenario YAML, suite files.
servobench_add_test(server controller_override LIBS servobench::scenario)
servobench_add_test(server metrics LIBS servobench::engine servobench::report)
servobench_add_test(server episode TSAN LIBS servobench::engine servobench::report)
# The episode runner's worker pool, an internal header of engine/.
servobench_add_test(server tick_pool TSAN LIBS servobench::engine)
target_include_directories(server_tick_pool_test PRIVATE ${PROJECT_SOURCE_DIR}/server/engine/src)
servobench_add_test(server controller_levels LIBS servobench::engine)
servobench_add_test(server mc_stats LIBS servobench::engine servobench::report)
servobench_add_test(server mc_runner TSAN LIBS servobench::engine servobench::report)
servobench_add_test(server outputs LIBS servobench::report)
servobench_add_test(server protocol LIBS servobench::protocol)
servobench_add_test(server protocol_errors LIBS servobench::protocol)
servobench_add_test(server protocol_framing LIBS servobench::protocol)
servobench_add_test(server lockstep LIBS servobench::lockstep)
servobench_add_test(server result_store TSAN LIBS servobench::service)
# Not in the sanitizer tree: OpenMPI's allocator hooks and LeakSanitizer do
# not mix, and the MPI code path is the same as the Release one.
if(TARGET servobench-mc AND MPIEXEC_EXECUTABLE AND NOT SERVOBENCH_SANITIZE)
  # Two ranks on this machine (CI runs as root: --allow-run-as-root --oversubscribe in the test).
  servobench_add_test(server mc_mpi E2E LIBS servobench::report servobench::scenario)
  target_compile_definitions(server_mc_mpi_test PRIVATE SERVOBENCH_MPIEXEC="${MPIEXEC_EXECUTABLE}"
                             SERVOBENCH_MC_EXECUTABLE="$<TARGET_FILE:servobench-mc>")
  add_dependencies(server_mc_mpi_test servobench-mc)
endif()
# End to end over loopback: raw sockets (Asio) against a Service on a free port.
find_package(Boost 1.74 REQUIRED COMPONENTS system)
servobench_add_test(server service TSAN E2E LIBS servobench::service Boost::system)
servobench_add_test(server service_load TSAN E2E LIBS servobench::service Boost::system)
# Remote controllers in lockstep: raw clients as the controller connection.
servobench_add_test(server service_remote TSAN E2E LIBS servobench::service Boost::system)
# Fault injection: misbehaving clients in-process; kill -9 and an unwritable
# data dir against the servobench-server executable.
# The timing-sensitive ones hold a check or a job with the service's test
# hooks (ServiceOptions::before_check, before_job), so none needs RUN_SERIAL.
servobench_add_test(server service_fault TSAN E2E LIBS servobench::service Boost::system)
target_compile_definitions(server_service_fault_test PRIVATE SERVOBENCH_SERVER_EXECUTABLE="$<TARGET_FILE:servobench-server>")
add_dependencies(server_service_fault_test servobench-server)
# Excitation flight -> identification (estimation/) -> paper_real flown with the identified model.
servobench_add_test(server identified_closed_loop E2E LIBS servobench::engine servobench::report servobench::estimation)
# The same with the Iris-type frame and Gazebo's motor model (two time constants, thrust ~ speed^2).
servobench_add_test(server gazebo_iris_identification E2E LIBS servobench::engine servobench::report servobench::estimation servobench::client)
target_include_directories(server_gazebo_iris_identification_test PRIVATE ${PROJECT_SOURCE_DIR}/tests/estimation)  # ulog_writer.h
# The Saltelli design and the sensitivity analysis; the Sobol' generator is
# checked against Boost.Random's (header-only, already a dependency).
servobench_add_test(server sobol_sequence LIBS servobench::scenario Boost::headers)
servobench_add_test(server montecarlo_design LIBS servobench::scenario)
servobench_add_test(server sensitivity LIBS servobench::engine)
servobench_add_test(server rendered_camera LIBS servobench::engine servobench::scenario)
# The web dashboard (server/http) over loopback: API routes, pages, auth, limits, live events.
servobench_add_test(server http E2E LIBS servobench::http servobench::service Boost::system)
# Accepted jobs survive a killed or stopped server (resume, --max-attempts, --no-resume): the executable.
servobench_add_test(server service_resume E2E LIBS servobench::service Boost::system)
add_dependencies(server_service_resume_test servobench-server)
# The dashboard in headless Chromium (DOM checks, screenshots in build/browser-artifacts, live progress over
# SSE, the XSS name), about 30 s, label `browser`: part of every ctest run but the sanitizer trees' (Chromium
# and the server executable there would add nothing the Release run does not check). Exit 77 (skipped) only
# where chromium is absent.
if(NOT SERVOBENCH_SANITIZE AND NOT SERVOBENCH_TSAN)
  add_test(NAME DashboardBrowser COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/http_browser_test.sh
           $<TARGET_FILE:servobench-server> ${PROJECT_SOURCE_DIR} ${CMAKE_BINARY_DIR}/browser-artifacts)
  set_tests_properties(DashboardBrowser PROPERTIES LABELS browser SKIP_RETURN_CODE 77 TIMEOUT 300)
endif()
# --video: the videos are read back with cv::VideoCapture.
find_package(OpenCV REQUIRED COMPONENTS core videoio)
servobench_add_test(server video LIBS servobench::report servobench::engine servobench::scenario opencv_core opencv_videoio)
target_include_directories(server_video_test SYSTEM PRIVATE ${OpenCV_INCLUDE_DIRS})
