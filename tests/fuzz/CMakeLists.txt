# Fuzzing: the same checks (fuzz_checks.h) serve two builds.
#  - SERVOBENCH_FUZZ=ON (clang only, its own tree; tests/fuzz/run.sh): one
#    libFuzzer executable per parser, fuzz_<target>. Only the parsers and the
#    checks are instrumented (-fsanitize=fuzzer-no-link,address,undefined);
#    physics/ and controllers/ (whose Validate() the scenario loader calls)
#    are linked plain, so the tree builds in minutes on two cores and the
#    coverage libFuzzer reports is the parsers'.
#  - the normal build (GCC): fuzz_replay_test replays tests/fuzz/seeds/ and
#    tests/fuzz/regressions/ through the checks (ctest -L fuzz).
set(SERVOBENCH_FUZZ_TARGETS protocol scenario flight_log ulog)  # and http, below
set(SERVOBENCH_FUZZ_PARSERS
  ${PROJECT_SOURCE_DIR}/server/protocol/src/protocol.cc
  ${PROJECT_SOURCE_DIR}/server/lockstep/src/lockstep.cc
  ${PROJECT_SOURCE_DIR}/server/scenario/src/scenario.cc
  ${PROJECT_SOURCE_DIR}/server/scenario/src/montecarlo.cc
  ${PROJECT_SOURCE_DIR}/server/scenario/src/text_file.cc
  ${PROJECT_SOURCE_DIR}/estimation/src/flight_log.cc
  ${PROJECT_SOURCE_DIR}/estimation/src/ulog.cc
  ${PROJECT_SOURCE_DIR}/estimation/src/ulog_export.cc)

if(SERVOBENCH_FUZZ)
  find_package(yaml-cpp REQUIRED)
  find_package(nlohmann_json 3.10 REQUIRED)
  set(_fuzz_flags -fsanitize=fuzzer-no-link,address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer -g)
  add_library(servobench_fuzz_parsers STATIC ${CMAKE_CURRENT_SOURCE_DIR}/fuzz_checks.cc ${SERVOBENCH_FUZZ_PARSERS})
  target_include_directories(servobench_fuzz_parsers PUBLIC
    ${PROJECT_SOURCE_DIR}/server/scenario/include ${PROJECT_SOURCE_DIR}/server/protocol/include
    ${PROJECT_SOURCE_DIR}/server/lockstep/include
    ${PROJECT_SOURCE_DIR}/estimation/include ${PROJECT_SOURCE_DIR}/tests/support)
  target_compile_options(servobench_fuzz_parsers PUBLIC ${_fuzz_flags})
  target_link_libraries(servobench_fuzz_parsers PUBLIC servobench::controllers servobench::physics
                        nlohmann_json::nlohmann_json yaml-cpp)
  target_link_options(servobench_fuzz_parsers PUBLIC -fsanitize=fuzzer,address,undefined)
  foreach(t ${SERVOBENCH_FUZZ_TARGETS})
    add_executable(fuzz_${t} ${CMAKE_CURRENT_SOURCE_DIR}/${t}_fuzz.cc)
    target_link_libraries(fuzz_${t} PRIVATE servobench_fuzz_parsers)
  endforeach()
  # http: Beast's request parser, the dashboard's router and its
  # authentication (server/http/src, instrumented) on a service whose parts
  # (service, engine, physics, ...) are linked plain.
  if(TARGET servobench::http)
    get_target_property(_http_sources servobench_http SOURCES)
    list(TRANSFORM _http_sources PREPEND ${PROJECT_SOURCE_DIR}/server/)
    add_executable(fuzz_http ${CMAKE_CURRENT_SOURCE_DIR}/http_fuzz.cc ${CMAKE_CURRENT_SOURCE_DIR}/http_checks.cc
                   ${_http_sources})
    target_include_directories(fuzz_http PRIVATE ${PROJECT_SOURCE_DIR}/server/http/include)
    target_compile_options(fuzz_http PRIVATE ${_fuzz_flags})
    target_link_options(fuzz_http PRIVATE -fsanitize=fuzzer,address,undefined)
    target_link_libraries(fuzz_http PRIVATE servobench::service)
  endif()
endif()

if(COMMAND servobench_add_test)
  servobench_add_test(fuzz replay LIBS servobench::scenario servobench::protocol servobench::lockstep servobench::estimation
                     servobench::http)
  target_sources(fuzz_replay_test PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/fuzz_checks.cc ${CMAKE_CURRENT_SOURCE_DIR}/http_checks.cc)
endif()
