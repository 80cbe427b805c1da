cmake_minimum_required(VERSION 3.22)
project(servobench VERSION 0.1.0 LANGUAGES CXX)

# servobench: IBVS-MPC benchmarking for quadrotors. One library per folder;
# the link graph is the architecture (docs/architecture.md):
#   controllers -> Eigen                      (flight-computer code, no middleware)
#   physics     -> Eigen, Bullet, OpenCV      (never a controller)
#   estimation  -> Eigen, Ceres               (flight logs, identification)
#   server/     scenario, engine, report, protocol, service and the two
#               executables; its own graph is in server/CMakeLists.txt
#   client      -> scenario, engine, report, protocol, plugin, estimation (never service)
#   examples/   controller plugins against the headers alone (servobench::plugin_api)
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(SERVOBENCH_WERROR "Treat warnings as errors" OFF)
option(SERVOBENCH_SANITIZE "Build with AddressSanitizer + UndefinedBehaviorSanitizer" OFF)
option(SERVOBENCH_TSAN "Build with ThreadSanitizer (not with SERVOBENCH_SANITIZE); tools/test.sh builds only the tests labelled tsan" OFF)
option(SERVOBENCH_NATIVE "Compile for the host CPU (-march=native)" OFF)
option(SERVOBENCH_BUILD_TESTS "Build the GoogleTest suite" ON)
option(SERVOBENCH_BUILD_BENCH "Build the Google Benchmark micro-benchmarks" ON)
option(SERVOBENCH_FUZZ "libFuzzer targets for the parsers (clang only, own tree: tests/fuzz/run.sh)" OFF)
option(SERVOBENCH_BUILD_PHYSICS "Build physics/ (needs Bullet and OpenCV); OFF builds the controller core alone" ON)

add_compile_options(-Wall -Wextra -Wpedantic -Wshadow -Wnon-virtual-dtor)
if(SERVOBENCH_WERROR)
  add_compile_options(-Werror)
endif()
if(SERVOBENCH_NATIVE)
  add_compile_options(-march=native)
endif()
if(SERVOBENCH_TSAN AND SERVOBENCH_SANITIZE)
  message(FATAL_ERROR "SERVOBENCH_TSAN and SERVOBENCH_SANITIZE cannot be combined (ThreadSanitizer and AddressSanitizer exclude each other): use two build trees")
endif()
if(SERVOBENCH_TSAN)
  add_compile_options(-fsanitize=thread -fno-omit-frame-pointer)
  add_link_options(-fsanitize=thread)
endif()
if(SERVOBENCH_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
  # Eigen allocates through glibc's malloc, which is 16-byte aligned, except
  # under -fsanitize=address, where it falls back to its own offset scheme.
  # Debian's libceres.a is built without ASan and links into the same
  # binaries: one matrix could then be allocated one way (an out-of-line
  # Eigen::internal::aligned_malloc taken from libceres.a) and freed the other
  # (found by ASan as a heap-buffer-overflow in handmade_aligned_free). ASan's
  # malloc is 16-byte aligned too, so every translation unit uses malloc.
  add_compile_definitions(EIGEN_MALLOC_ALREADY_ALIGNED=1)
endif()

# The linker. About 100 test executables per tree link Ceres, OpenCV, Bullet
# and Boost; lld links them several times faster than GNU ld (docs/testing.md,
# "CI time"). `auto` uses lld when the compiler can drive it (Debian package
# `lld`, which tools/setup.sh installs) and the default linker otherwise.
set(SERVOBENCH_LINKER auto CACHE STRING "Linker: auto (lld if available, else the compiler's default), lld, gold or default")
set_property(CACHE SERVOBENCH_LINKER PROPERTY STRINGS auto lld gold default)
include(CheckLinkerFlag)
if(SERVOBENCH_LINKER STREQUAL "auto")
  check_linker_flag(CXX -fuse-ld=lld SERVOBENCH_HAVE_LLD)
  if(SERVOBENCH_HAVE_LLD)
    add_link_options(-fuse-ld=lld)
  endif()
elseif(SERVOBENCH_LINKER MATCHES "^(lld|gold)$")
  add_link_options(-fuse-ld=${SERVOBENCH_LINKER})
elseif(NOT SERVOBENCH_LINKER STREQUAL "default")
  message(FATAL_ERROR "SERVOBENCH_LINKER is '${SERVOBENCH_LINKER}': accepted are auto, lld, gold and default")
endif()

if(SERVOBENCH_FUZZ AND NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "SERVOBENCH_FUZZ needs clang (libFuzzer): -DCMAKE_CXX_COMPILER=clang++")
endif()

find_package(Eigen3 3.4 REQUIRED NO_MODULE)

add_subdirectory(controllers)
add_subdirectory(estimation)
if(SERVOBENCH_BUILD_PHYSICS AND EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/physics/CMakeLists.txt)
  add_subdirectory(physics)
endif()
if(TARGET servobench::physics)
  add_subdirectory(server)
endif()
add_subdirectory(client)
add_subdirectory(examples)

if(SERVOBENCH_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(SERVOBENCH_FUZZ AND NOT SERVOBENCH_BUILD_TESTS AND TARGET servobench::physics)
  add_subdirectory(tests/fuzz)   # the libFuzzer targets alone (tests/fuzz/run.sh)
endif()
if(SERVOBENCH_BUILD_BENCH)
  add_subdirectory(bench)
endif()
