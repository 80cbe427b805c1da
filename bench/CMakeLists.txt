find_package(benchmark REQUIRED)

add_executable(mpc_benchmark mpc_benchmark.cc)
target_link_libraries(mpc_benchmark PRIVATE servobench::controllers benchmark::benchmark)

if(TARGET servobench::physics AND EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/physics.cmake)
  include(${CMAKE_CURRENT_SOURCE_DIR}/physics.cmake)
endif()

# The closed loop end to end: realtime factor of the shipped scenarios
# (the same loop `servobench bench run` times).
if(TARGET servobench::engine)
  add_executable(episode_benchmark episode_benchmark.cc)
  target_link_libraries(episode_benchmark PRIVATE servobench::engine benchmark::benchmark)
  target_include_directories(episode_benchmark PRIVATE ${PROJECT_SOURCE_DIR}/tests/support)
  # The sensitivity analysis of 10,000 trials x 14 fields (<= 1 s on one core).
  add_executable(sensitivity_benchmark sensitivity_benchmark.cc)
  target_link_libraries(sensitivity_benchmark PRIVATE servobench::engine benchmark::benchmark)
endif()

# Remote controllers in lockstep on loopback: ticks/s of a server driven by the C++ client.
if(TARGET servobench::service)
  add_executable(lockstep_benchmark lockstep_benchmark.cc)
  target_link_libraries(lockstep_benchmark PRIVATE servobench::client servobench::service benchmark::benchmark)
  target_include_directories(lockstep_benchmark PRIVATE ${PROJECT_SOURCE_DIR}/tests/support)
endif()

# Identification of a 60 s flight log (<= 1 s on one core).
add_executable(identification_benchmark identification_benchmark.cc)
target_link_libraries(identification_benchmark PRIVATE servobench::estimation benchmark::benchmark)
target_include_directories(identification_benchmark PRIVATE ${PROJECT_SOURCE_DIR}/tests/estimation)

# A controller plugin per tick: the example law of examples/plugin_ibvs_pd
# through the plugin (loaded, virtual Step) against the same law compiled in.
if(TARGET servobench::plugin)
  add_executable(plugin_benchmark plugin_benchmark.cc)
  target_link_libraries(plugin_benchmark PRIVATE benchmark::benchmark)
  servobench_plugin_host(plugin_benchmark)
  target_include_directories(plugin_benchmark PRIVATE ${PROJECT_SOURCE_DIR}/examples/plugin_ibvs_pd
                                                     ${PROJECT_SOURCE_DIR}/tests/support)
  target_compile_options(plugin_benchmark PRIVATE -ffp-contract=off)  # as the plugin (ibvs_pd_law.h)
  add_dependencies(plugin_benchmark servobench_ibvs_pd)
endif()

# The rendered camera per frame: render + detect, ROI vs full frame, blur.
if(TARGET servobench::physics)
  add_executable(render_benchmark render_benchmark.cc)
  target_link_libraries(render_benchmark PRIVATE servobench::physics benchmark::benchmark)
endif()
if(TARGET servobench::physics)
  # Not a benchmark: prints the detection-range table of docs/rendered_camera.md.
  add_executable(detection_range detection_range.cc)
  target_link_libraries(detection_range PRIVATE servobench::physics)
endif()
# The web dashboard under load: API/page p99 latency with 50 clients and the
# simulation's throughput with and without them (docs/performance.md).
if(TARGET servobench::http)
  find_package(Boost 1.74 REQUIRED COMPONENTS system)
  add_executable(dashboard_load dashboard_load.cc)
  target_link_libraries(dashboard_load PRIVATE servobench::http servobench::service Boost::system)
  target_include_directories(dashboard_load PRIVATE ${PROJECT_SOURCE_DIR}/tests/support)
endif()
