find_package(GTest REQUIRED)
find_package(nlohmann_json 3.10 REQUIRED)
include(GoogleTest)

# How test code is compiled. Test code is the bulk of the build (87 of 196
# translation units) and most of a test's compile time is the optimiser and
# the parsing of GoogleTest, Eigen and nlohmann-json. Two cuts, neither of
# which touches what is tested (the libraries under test keep the tree's
# flags: -O3 in Release):
# - In a Release tree the test units compile with -O1 (a unit: 18 s -> 8 s of
#   CPU); the sanitizer trees already use -O1 for everything. Without
#   -ffast-math GCC does not reorder floating-point arithmetic at any -O
#   level, so a test computes the same numbers.
# - One precompiled header per build tree (servobench_test_pch) for the
#   headers nearly every test includes; each test reuses it (REUSE_FROM), so
#   it is parsed once instead of 74 times. It needs the same flags as the
#   tests, hence one option list for both. ccache caches it and the units
#   that use it only with sloppiness pch_defines,time_macros (tools/test.sh
#   sets it; see docs/testing.md).
option(SERVOBENCH_TEST_PCH "Precompile the headers most tests include (GoogleTest, Eigen, nlohmann-json, the standard library) once per tree" ON)
set(servobench_test_compile_options $<$<CONFIG:Release>:-O1>)
if(SERVOBENCH_TEST_PCH)
  add_library(servobench_test_pch OBJECT ${PROJECT_SOURCE_DIR}/tests/support/pch.cc)
  target_link_libraries(servobench_test_pch PRIVATE GTest::gtest Eigen3::Eigen nlohmann_json::nlohmann_json)
  target_compile_options(servobench_test_pch PRIVATE ${servobench_test_compile_options})
  target_precompile_headers(servobench_test_pch PRIVATE
    <gtest/gtest.h> <Eigen/Core> <Eigen/Geometry> <nlohmann/json.hpp>
    <algorithm> <cmath> <filesystem> <fstream> <random> <sstream> <string> <vector>)
endif()

# servobench_add_test(<folder> <unit> [TSAN] [E2E] LIBS ... [SERIAL Suite.Test ...]):
# builds tests/<folder>/<unit>_test.cc into <folder>_<unit>_test and registers
# every TEST with ctest, labelled with the folder name (so `ctest -L
# controllers` runs one folder's tests).
# TSAN marks a unit whose tests exercise threads (server, worker pool): the
# `tsan_tests` target builds them, and in a -DSERVOBENCH_TSAN=ON tree they are
# labelled `tsan` (tools/test.sh builds that target there and runs ctest -L tsan).
# E2E marks end-to-end tests (a loopback service, a spawned executable, the
# whole identification chain): their label gets the suffix `_e2e`, so
# `ctest -L e2e` selects them and `ctest -L server` still does (ctest -L is a
# regular expression). One label only: gtest_discover_tests splits a
# list-valued LABELS into separate properties.
# SERIAL names tests that measure wall-clock time (timeouts, fairness,
# responsiveness): each is registered on its own with RUN_SERIAL, so ctest
# -j runs nothing beside it and a loaded machine cannot make it flake.
function(servobench_add_test folder unit)
  cmake_parse_arguments(ARG "TSAN;E2E" "" "LIBS;SERIAL" ${ARGN})
  set(target ${folder}_${unit}_test)
  add_executable(${target} ${PROJECT_SOURCE_DIR}/tests/${folder}/${unit}_test.cc)
  target_link_libraries(${target} PRIVATE ${ARG_LIBS} GTest::gtest GTest::gtest_main)
  # test_paths.h and the other header-only helpers of tests/support.
  target_include_directories(${target} PRIVATE ${PROJECT_SOURCE_DIR}/tests/support)
  target_compile_options(${target} PRIVATE ${servobench_test_compile_options})
  if(SERVOBENCH_TEST_PCH)
    target_link_libraries(${target} PRIVATE Eigen3::Eigen nlohmann_json::nlohmann_json)
    target_precompile_headers(${target} REUSE_FROM servobench_test_pch)
  endif()
  set(label ${folder})
  if(ARG_TSAN)
    set_property(GLOBAL APPEND PROPERTY SERVOBENCH_TSAN_TARGETS ${target})
    if(SERVOBENCH_TSAN)
      set(label tsan)
    endif()
  endif()
  if(ARG_E2E)
    set(label ${label}_e2e)
  endif()
  set(filter "*")
  if(ARG_SERIAL)
    list(JOIN ARG_SERIAL ":" serial)
    set(filter "-${serial}")
    foreach(test ${ARG_SERIAL})
      add_test(NAME ${test} COMMAND ${target} --gtest_filter=${test})
      set_tests_properties(${test} PROPERTIES LABELS ${label} RUN_SERIAL TRUE)
    endforeach()
  endif()
  gtest_discover_tests(${target} TEST_FILTER ${filter} PROPERTIES LABELS ${label} DISCOVERY_TIMEOUT 60)
endfunction()

add_subdirectory(support)
add_subdirectory(controllers)
add_subdirectory(estimation)
if(TARGET servobench::physics)
  add_subdirectory(physics)
  add_subdirectory(server)
  add_subdirectory(plugin)
  add_subdirectory(fuzz)
endif()
add_subdirectory(client)
add_subdirectory(python)

# Everything labelled tsan (servobench_add_test(... TSAN)), for the ThreadSanitizer tree.
get_property(servobench_tsan_targets GLOBAL PROPERTY SERVOBENCH_TSAN_TARGETS)
add_custom_target(tsan_tests DEPENDS ${servobench_tsan_targets})
