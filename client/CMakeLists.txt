find_package(CLI11 REQUIRED)
find_package(nlohmann_json 3.10 REQUIRED)

# servobench::client: the commands behind the CLI (testable without a process).
add_library(servobench_client src/mpc_bench.cc)
add_library(servobench::client ALIAS servobench_client)
target_include_directories(servobench_client PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)
target_link_libraries(servobench_client PUBLIC servobench::controllers nlohmann_json::nlohmann_json)
if(TARGET servobench::server)
  # `run` and `bench run` need the episode runner (built with physics).
  target_sources(servobench_client PRIVATE src/run_command.cc src/remote.cc src/mc_command.cc)
  find_package(Boost 1.74 REQUIRED COMPONENTS system)
  target_link_libraries(servobench_client PRIVATE Boost::system)
  target_link_libraries(servobench_client PUBLIC servobench::server)
  target_compile_definitions(servobench_client PUBLIC SERVOBENCH_HAVE_SERVER=1)
endif()

add_executable(servobench src/main.cc)
target_link_libraries(servobench PRIVATE servobench::client CLI11::CLI11 nlohmann_json::nlohmann_json)

# `servobench identify` (issue 7): estimation/ identification, model file as YAML.
find_package(yaml-cpp REQUIRED)
target_sources(servobench_client PRIVATE src/identify_command.cc)
target_link_libraries(servobench_client PUBLIC servobench::estimation PRIVATE yaml-cpp)

# `servobench log info|messages|export` (issue 7): PX4 ULog (estimation/ulog*.h); the mapping YAML is read here.
find_package(yaml-cpp REQUIRED)
target_sources(servobench_client PRIVATE src/log_command.cc)
target_link_libraries(servobench_client PUBLIC servobench::estimation PRIVATE yaml-cpp)
