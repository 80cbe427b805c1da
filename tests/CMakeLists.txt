find_package(GTest REQUIRED)
include(GoogleTest)

# servobench_add_test(<folder> <unit> LIBS ...): builds tests/<folder>/<unit>_test.cc
# into <folder>_<unit>_test and registers every TEST with ctest, labelled with
# the folder name (so `ctest -L controllers` runs one folder's tests).
function(servobench_add_test folder unit)
  cmake_parse_arguments(ARG "" "" "LIBS" ${ARGN})
  set(target ${folder}_${unit}_test)
  add_executable(${target} ${PROJECT_SOURCE_DIR}/tests/${folder}/${unit}_test.cc)
  target_link_libraries(${target} PRIVATE ${ARG_LIBS} GTest::gtest GTest::gtest_main)
  gtest_discover_tests(${target} PROPERTIES LABELS ${folder} DISCOVERY_TIMEOUT 60)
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
if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/client/CMakeLists.txt)
  add_subdirectory(client)
endif()
