#!/usr/bin/env bash
# Writes tests/data/mpc_bench_ipopt.csv anew: Ipopt's solution of every solve
# of `servobench bench mpc`'s standard set (20 seeds x 300 steps), which
# MpcBench.EverySolveOfTheStandardSetMatchesIpopt compares the structured
# solver with. Run it after a change of the standard set (client/mpc_bench.cc)
# or of the QP (controllers/mpc_qp.*), then check the diff and commit it.
# Takes about two minutes (Ipopt, about 20 ms a solve).
set -euo pipefail
cd "$(dirname "$0")/.."
cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release >/dev/null
cmake --build build --target client_mpc_bench_test
SERVOBENCH_REGENERATE_MPC_REFERENCE=1 ./build/tests/client/client_mpc_bench_test \
  --gtest_filter=MpcBench.EverySolveOfTheStandardSetMatchesIpopt
