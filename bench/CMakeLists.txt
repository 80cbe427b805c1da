find_package(benchmark REQUIRED)

add_executable(mpc_benchmark mpc_benchmark.cc)
target_link_libraries(mpc_benchmark PRIVATE servobench::controllers benchmark::benchmark)

if(TARGET servobench::physics AND EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/physics.cmake)
  include(${CMAKE_CURRENT_SOURCE_DIR}/physics.cmake)
endif()
