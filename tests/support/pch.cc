// The translation unit that builds the tests' precompiled header
// (servobench_test_pch in tests/CMakeLists.txt). CMake adds the headers to
// compile; this file itself has nothing to compile.
