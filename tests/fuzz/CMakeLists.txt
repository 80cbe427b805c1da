# Fuzzing (issue 8): the same checks (fuzz_checks.h) serve two builds.
#  - SERVOBENCH_FUZZ=ON (clang only, its own tree; tests/fuzz/run.sh): one
#    libFuzzer executable per parser, fuzz_<target>. Only the parsers and the
#    checks are instrumented (-fsanitize=fuzzer-no-link,address,undefined);
#    physics/ and controllers/ (whose Validate() the scenario loader calls)
#    are linked plain, so the tree builds in minutes on two cores and the
#    coverage libFuzzer reports is the parsers'.
#  - the normal build (GCC): fuzz_replay_test replays tests/fuzz/seeds/ and
#    tests/fuzz/regressions/ through the checks (ctest -L fuzz).
# A target exists once its parser is: flight_log with
# estimation/src/flight_log.cc, ulog with estimation/src/ulog.cc.
set(SERVOBENCH_FUZZ_DEFS SERVOBENCH_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
set(SERVOBENCH_FUZZ_TARGETS protocol scenario)
set(SERVOBENCH_FUZZ_PARSERS ${PROJECT_SOURCE_DIR}/server/src/protocol.cc ${PROJECT_SOURCE_DIR}/server/src/scenario.cc
                            ${PROJECT_SOURCE_DIR}/server/src/montecarlo.cc)
# Small helpers the parsers call (present once they exist).
foreach(helper text_file)
  if(EXISTS ${PROJECT_SOURCE_DIR}/server/src/${helper}.cc)
    list(APPEND SERVOBENCH_FUZZ_PARSERS ${PROJECT_SOURCE_DIR}/server/src/${helper}.cc)
  endif()
endforeach()
set(SERVOBENCH_FUZZ_REPLAY_LIBS servobench::server)
get_target_property(_fuzz_estimation_type servobench_estimation TYPE)
if(NOT _fuzz_estimation_type STREQUAL "INTERFACE_LIBRARY")
  if(EXISTS ${PROJECT_SOURCE_DIR}/estimation/src/flight_log.cc OR EXISTS ${PROJECT_SOURCE_DIR}/estimation/src/ulog.cc)
    list(APPEND SERVOBENCH_FUZZ_REPLAY_LIBS servobench::estimation)
  endif()
  if(EXISTS ${PROJECT_SOURCE_DIR}/estimation/src/flight_log.cc)
    list(APPEND SERVOBENCH_FUZZ_TARGETS flight_log)
    list(APPEND SERVOBENCH_FUZZ_DEFS SERVOBENCH_FUZZ_HAVE_FLIGHT_LOG)
    list(APPEND SERVOBENCH_FUZZ_PARSERS ${PROJECT_SOURCE_DIR}/estimation/src/flight_log.cc)
  endif()
  # (ulog_fuzz.cc lands with CheckUlog; until then the reader alone must not enable the target)
  if(EXISTS ${PROJECT_SOURCE_DIR}/estimation/src/ulog.cc AND EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/ulog_fuzz.cc)
    list(APPEND SERVOBENCH_FUZZ_TARGETS ulog)
    list(APPEND SERVOBENCH_FUZZ_DEFS SERVOBENCH_FUZZ_HAVE_ULOG)
    list(APPEND SERVOBENCH_FUZZ_PARSERS ${PROJECT_SOURCE_DIR}/estimation/src/ulog.cc)
    if(EXISTS ${PROJECT_SOURCE_DIR}/estimation/src/ulog_export.cc)
      list(APPEND SERVOBENCH_FUZZ_DEFS SERVOBENCH_FUZZ_HAVE_ULOG_EXPORT)
      list(APPEND SERVOBENCH_FUZZ_PARSERS ${PROJECT_SOURCE_DIR}/estimation/src/ulog_export.cc)
    endif()
  endif()
endif()

if(SERVOBENCH_FUZZ)
  find_package(yaml-cpp REQUIRED)
  find_package(nlohmann_json 3.10 REQUIRED)
  set(_fuzz_flags -fsanitize=fuzzer-no-link,address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer -g)
  add_library(servobench_fuzz_parsers STATIC ${CMAKE_CURRENT_SOURCE_DIR}/fuzz_checks.cc ${SERVOBENCH_FUZZ_PARSERS})
  target_include_directories(servobench_fuzz_parsers PUBLIC ${PROJECT_SOURCE_DIR}/server/include
                             ${PROJECT_SOURCE_DIR}/estimation/include)
  target_compile_definitions(servobench_fuzz_parsers PUBLIC ${SERVOBENCH_FUZZ_DEFS})
  target_compile_options(servobench_fuzz_parsers PUBLIC ${_fuzz_flags})
  target_link_libraries(servobench_fuzz_parsers PUBLIC servobench::controllers servobench::physics
                        nlohmann_json::nlohmann_json yaml-cpp)
  target_link_options(servobench_fuzz_parsers PUBLIC -fsanitize=fuzzer,address,undefined)
  foreach(t ${SERVOBENCH_FUZZ_TARGETS})
    add_executable(fuzz_${t} ${CMAKE_CURRENT_SOURCE_DIR}/${t}_fuzz.cc)
    target_link_libraries(fuzz_${t} PRIVATE servobench_fuzz_parsers)
  endforeach()
endif()

if(COMMAND servobench_add_test)
  servobench_add_test(fuzz replay LIBS ${SERVOBENCH_FUZZ_REPLAY_LIBS})
  target_sources(fuzz_replay_test PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/fuzz_checks.cc)
  target_compile_definitions(fuzz_replay_test PRIVATE ${SERVOBENCH_FUZZ_DEFS})
endif()
