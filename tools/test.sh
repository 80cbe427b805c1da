#!/usr/bin/env bash
# The test command (README, command 2; .ci/run calls exactly this):
# set up, build Release with warnings as errors, run every test; then build
# the tests again with AddressSanitizer + UndefinedBehaviorSanitizer in a
# separate tree and run them there too; then build only the server and
# worker-pool tests (label tsan) with ThreadSanitizer in a third tree and run
# those.
set -euo pipefail
cd "$(dirname "$0")/.."
jobs=$(nproc 2>/dev/null || echo 2)

bash tools/setup.sh

# ccache for every tree. The base directory is this checkout, so the paths in
# the compile commands are relative and a fresh clone in any other folder
# hits the cache that earlier builds (of any clone) filled; no_hash_dir lets
# the -g1 sanitizer trees hit too. Nothing in a compile command names the
# checkout (tests find the source tree at run time: tests/support/test_paths.h).
export CCACHE_BASEDIR="$PWD"
export CCACHE_NOHASHDIR=true
# The tests' precompiled header (tests/CMakeLists.txt) is cacheable only
# with these two: ccache cannot see __DATE__/__TIME__ or #defines through a
# precompiled header.
export CCACHE_SLOPPINESS=pch_defines,time_macros
export CCACHE_MAXSIZE="${CCACHE_MAXSIZE:-8G}"
cache=(-DCMAKE_CXX_COMPILER_LAUNCHER=ccache)
ccache --zero-stats >/dev/null

echo "== Release build (warnings are errors) =="
cmake -S . -B build -G Ninja "${cache[@]}" -DCMAKE_BUILD_TYPE=Release -DSERVOBENCH_WERROR=ON >/dev/null
cmake --build build -j"$jobs"
ctest --test-dir build --output-on-failure -j"$jobs"

# The sanitizer trees compile with -O1 -g1 (line tables only): what the
# sanitizers' documentation recommends, and 2.4x faster to compile than
# RelWithDebInfo's -O2 -g (mpc_qp.cc under ASan: 73 s against 177 s), with
# file:line in every report still.
sanitizer_flags="-O1 -g1 -DNDEBUG"

echo "== AddressSanitizer + UndefinedBehaviorSanitizer build =="
cmake -S . -B build-asan -G Ninja "${cache[@]}" -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="$sanitizer_flags" \
  -DSERVOBENCH_WERROR=ON -DSERVOBENCH_SANITIZE=ON -DSERVOBENCH_BUILD_BENCH=OFF >/dev/null
cmake --build build-asan -j"$jobs"
ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 \
  ctest --test-dir build-asan --output-on-failure -j"$jobs"

echo "== ThreadSanitizer build (server and worker-pool tests, label tsan) =="
cmake -S . -B build-tsan -G Ninja "${cache[@]}" -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="$sanitizer_flags" \
  -DSERVOBENCH_WERROR=ON -DSERVOBENCH_TSAN=ON -DSERVOBENCH_BUILD_BENCH=OFF >/dev/null
cmake --build build-tsan -j"$jobs" --target tsan_tests
# Suppressions: only proven third-party false positives, each justified in the file.
TSAN_OPTIONS="halt_on_error=1:second_deadlock_stack=1:suppressions=$PWD/tools/tsan.supp" \
  ctest --test-dir build-tsan --output-on-failure -j"$jobs" -L tsan

echo "== ccache (this run) =="
ccache --show-stats | grep -E 'Hits|Misses|Cache size' || true
