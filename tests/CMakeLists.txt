find_package(GTest REQUIRED)
include(GoogleTest)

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
