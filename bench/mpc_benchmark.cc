// Micro-benchmarks of the MPC core. The closed-loop statistics users quote
// come from `servobench bench mpc`; these isolate the pieces.
#include <benchmark/benchmark.h>

#include "servobench/controllers/discretization.h"
#include "servobench/controllers/mpc_qp.h"
#include "servobench/controllers/riccati.h"

namespace {

using namespace servobench::controllers;

std::shared_ptr<const MpcQp> MakeQp(int horizon, TerminalConstraint terminal) {
  QuadrotorParams params;
  const auto lin = LinearizeAtHover(params);
  MpcOptions options;
  options.horizon = horizon;
  options.terminal = terminal;
  servobench::Result<std::shared_ptr<const MpcQp>> qp =
      MpcQp::Create(DiscretizeZoh(lin.A_c, lin.B_c, 0.01), params, options);
  return qp ? std::move(qp).value() : nullptr;
}

// No active constraint: the precomputed Riccati pass and the constraint check.
void BM_SolveUnconstrained(benchmark::State& st) {
  auto qp = MakeQp(static_cast<int>(st.range(0)), TerminalConstraint::kRiccati);
  MpcWorkspace ws(*qp);
  State x0 = State::Zero();
  x0[0] = 0.05;
  const State ref = State::Zero();
  for (auto _ : st) {
    const MpcSolution& sol = qp->Solve(x0, {&ref, 1}, ws);
    benchmark::DoNotOptimize(sol.du[0]);
  }
}
BENCHMARK(BM_SolveUnconstrained)->Arg(10)->Arg(20)->Arg(40)->Arg(80);

// A 1 m/s velocity error in all three axes: torque and tilt bounds active.
void BM_SolveConstrainedCold(benchmark::State& st) {
  auto qp = MakeQp(static_cast<int>(st.range(0)), TerminalConstraint::kRiccati);
  MpcWorkspace ws(*qp);
  State x0 = State::Zero();
  x0.head<3>().setConstant(1.0);
  const State ref = State::Zero();
  int iterations = 0;
  for (auto _ : st) {
    ws.Reset();
    const MpcSolution& sol = qp->Solve(x0, {&ref, 1}, ws);
    iterations = sol.iterations;
    benchmark::DoNotOptimize(sol.du[0]);
  }
  st.counters["iterations"] = iterations;
}
BENCHMARK(BM_SolveConstrainedCold)->Arg(10)->Arg(20)->Arg(40);

void BM_SolveEqualityInfeasible(benchmark::State& st) {
  auto qp = MakeQp(10, TerminalConstraint::kEquality);
  MpcWorkspace ws(*qp);
  State x0 = State::Zero();
  x0[0] = 0.1;
  const State ref = State::Zero();
  for (auto _ : st) {
    const MpcSolution& sol = qp->Solve(x0, {&ref, 1}, ws);
    benchmark::DoNotOptimize(sol.status);
  }
}
BENCHMARK(BM_SolveEqualityInfeasible);

void BM_Setup(benchmark::State& st) {
  for (auto _ : st) {
    auto qp = MakeQp(static_cast<int>(st.range(0)), TerminalConstraint::kRiccati);
    benchmark::DoNotOptimize(qp.get());
  }
}
BENCHMARK(BM_Setup)->Arg(10)->Arg(80)->Unit(benchmark::kMicrosecond);

}  // namespace

BENCHMARK_MAIN();
