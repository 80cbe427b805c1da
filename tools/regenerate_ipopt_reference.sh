#!/usr/bin/env bash
# Writes the stored Ipopt solutions of the `servobench bench mpc` standard
# sets anew, which the bench tests compare the structured solvers with:
#   mpc      tests/data/mpc_bench_ipopt.csv: every solve of `bench mpc`
#            (20 seeds x 300 steps; MpcBench.EverySolveOfTheStandardSetMatchesIpopt).
#            About two minutes (Ipopt, about 20 ms a solve).
#   ltv_mpc  tests/data/ltv_mpc_bench_ipopt.csv: every QP of
#            `bench mpc --controller ibvs_ltv_mpc` (2 cases x 5 seeds x 300
#            ticks, N = 20; LtvMpcBench.EverySolveOfTheStandardSetMatchesIpopt).
#            About 15 minutes on a loaded 2-core machine (3000 solves of about
#            900 variables).
# Run it after a change of a set (client/src/mpc_bench.cc, ltv_mpc_bench.cc),
# of a controller's QP (controllers/ mpc_qp.*, ltv_mpc.*, ltv_qp.*,
# image_dynamics.*) or of the references (tests/support/reference_*,
# ipopt_qp.*), then check the diff and commit it.
#   tools/regenerate_ipopt_reference.sh mpc|ltv_mpc|all
set -euo pipefail
cd "$(dirname "$0")/.."
which="${1:-}"
case "$which" in
  mpc) sets=(mpc) ;;
  ltv_mpc) sets=(ltv_mpc) ;;
  all) sets=(mpc ltv_mpc) ;;
  *) echo "usage: $0 mpc|ltv_mpc|all" >&2; exit 2 ;;
esac
cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release >/dev/null
for set in "${sets[@]}"; do
  case "$set" in
    mpc) test=client_mpc_bench_test; filter=MpcBench.EverySolveOfTheStandardSetMatchesIpopt ;;
    ltv_mpc) test=client_ltv_mpc_bench_test; filter=LtvMpcBench.EverySolveOfTheStandardSetMatchesIpopt ;;
  esac
  cmake --build build --target "$test"
  SERVOBENCH_REGENERATE_MPC_REFERENCE=1 "./build/tests/client/$test" --gtest_filter="$filter"
done
