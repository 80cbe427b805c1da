find_package(GTest REQUIRED)
include(GoogleTest)

# servobench_add_test(<folder> <unit> LIBS ...): builds tests/<folder>/<unit>_test.cc
# into <folder>_<unit>_test and registers every TEST with ctest, labelled with
# the folder name (so `ctest -L controllers` runs one folder's tests).
# TSAN marks a unit whose tests exercise threads (server, worker pool): the
# `tsan_tests` target builds them, and in a -DSERVOBENCH_TSAN=ON tree they are
# labelled `tsan` (tools/test.sh builds that target there and runs ctest -L tsan).
function(servobench_add_test folder unit)
  cmake_parse_arguments(ARG "TSAN" "" "LIBS" ${ARGN})
  set(target ${folder}_${unit}_test)
  add_executable(${target} ${PROJECT_SOURCE_DIR}/tests/${folder}/${unit}_test.cc)
  target_link_libraries(${target} PRIVATE ${ARG_LIBS} GTest::gtest GTest::gtest_main)
  set(label ${folder})
  if(ARG_TSAN)
    set_property(GLOBAL APPEND PROPERTY SERVOBENCH_TSAN_TARGETS ${target})
    # One label only: gtest_discover_tests splits a list-valued LABELS into
    # separate properties. In the ThreadSanitizer tree these units are `tsan`.
    if(SERVOBENCH_TSAN)
      set(label tsan)
    endif()
  endif()
  gtest_discover_tests(${target} PROPERTIES LABELS ${label} DISCOVERY_TIMEOUT 60)
endfunction()

if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/support/CMakeLists.txt)
  add_subdirectory(support)
endif()
add_subdirectory(controllers)
add_subdirectory(estimation)
if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/physics/CMakeLists.txt AND TARGET servobench::physics)
  add_subdirectory(physics)
endif()
if(TARGET servobench::server)
  add_subdirectory(server)
endif()
if(TARGET servobench::server)
  add_subdirectory(fuzz)
endif()
if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/client/CMakeLists.txt)
  add_subdirectory(client)
endif()

# Everything labelled tsan (servobench_add_test(... TSAN)), for the ThreadSanitizer tree.
get_property(servobench_tsan_targets GLOBAL PROPERTY SERVOBENCH_TSAN_TARGETS)
add_custom_target(tsan_tests DEPENDS ${servobench_tsan_targets})
