#!/usr/bin/env bash
# Writes tests/data/ltv_mpc_bench_ipopt.csv anew: Ipopt's solution of every QP
# of `servobench bench mpc --controller ibvs_ltv_mpc`'s standard set (2 cases
# x 5 seeds x 300 ticks, N = 20), which
# LtvMpcBench.EverySolveOfTheStandardSetMatchesIpopt compares the structured
# solver with. Run it after a change of the set (client/src/ltv_mpc_bench.cc),
# of the controller's QP (controllers/ ltv_mpc.*, ltv_qp.*, image_dynamics.*)
# or of the reference (tests/support/reference_ltv_qp.*), then check the diff
# and commit it. Takes about 15 minutes on a loaded 2-core machine (3000
# Ipopt solves of about 900 variables).
set -euo pipefail
cd "$(dirname "$0")/.."
cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release >/dev/null
cmake --build build --target client_ltv_mpc_bench_test
SERVOBENCH_REGENERATE_MPC_REFERENCE=1 ./build/tests/client/client_ltv_mpc_bench_test \
  --gtest_filter=LtvMpcBench.EverySolveOfTheStandardSetMatchesIpopt
