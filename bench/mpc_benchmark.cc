// Micro-benchmarks of the MPC core. The closed-loop statistics users quote
// come from `servobench bench mpc`; these isolate the pieces.
#include <benchmark/benchmark.h>

#include <Eigen/Geometry>

#include "servobench/controllers/discretization.h"
#include "servobench/controllers/ltv_mpc.h"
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

// ibvs_ltv_mpc: one whole control tick (roll-out, linearisation, the LTV QP)
// with the 4-point target 1.3 m ahead (arg 0: horizon N) and the goal seen
// from 0.3 m to the left, the vehicle moving at 0.2 m/s. Arg 1 = 1 puts the
// vehicle 0.45 m from the target with a 150 px margin, so that the
// field-of-view rows are active.
void BM_LtvMpcStep(benchmark::State& st) {
  const int horizon = static_cast<int>(st.range(0));
  const bool near_border = st.range(1) != 0;
  ControllerSetup setup;
  setup.mount.R_BC.col(0) = -Eigen::Vector3d::UnitY();
  setup.mount.R_BC.col(1) = -Eigen::Vector3d::UnitZ();
  setup.mount.R_BC.col(2) = Eigen::Vector3d::UnitX();
  setup.num_points = 4;
  std::vector<Eigen::Vector3d> target;
  for (double dy : {-0.15, 0.15})
    for (double dz : {-0.15, 0.15}) target.emplace_back(1.3, dy, 1.5 + dz);
  auto camera = [&](const Eigen::Vector3d& p_B, const Eigen::Vector3d& p_W) {
    return Eigen::Vector3d(setup.mount.R_BC.transpose() * (p_W - p_B));
  };
  std::vector<FeatureGoal> goal;
  for (const auto& p : target) {
    const Eigen::Vector3d c = camera({0.0, 0.3, 1.5}, p);
    goal.push_back({c.head<2>() / c.z(), c.z()});
  }
  setup.goal = goal;
  const Eigen::Vector3d p_B(near_border ? 0.85 : 0.0, 0.0, 1.5);
  std::vector<FeatureSample> features(4);
  for (int i = 0; i < 4; ++i) {
    const Eigen::Vector3d c = camera(p_B, target[i]);
    features[i].normalized = c.head<2>() / c.z();
    features[i].depth_m = c.z();
    features[i].valid = true;
  }
  std::vector<std::pair<std::string, Params>> params = {{"horizon", Params::Scalar(std::to_string(horizon))}};
  if (near_border) params.emplace_back("fov_margin_px", Params::Scalar("150"));
  const Params p = Params::Map(std::move(params));
  VisualServoOptions servo;
  auto controller = LtvMpcControllerType().create({p, servo});
  if (!controller || !(*controller)->Reset(setup)) {
    st.SkipWithError("ibvs_ltv_mpc: create or reset failed");
    return;
  }
  Observation obs;
  obs.features = features;
  obs.desired = goal;
  obs.v_W_mps = {0.0, 0.2, 0.0};
  (*controller)->Step(obs);
  for (auto _ : st) benchmark::DoNotOptimize((*controller)->Step(obs).value);
  const auto* ltv = dynamic_cast<const IbvsLtvMpc*>(controller->get());
  st.counters["iterations"] = (*controller)->report().iterations;
  st.counters["working_set"] = static_cast<double>(ltv->qp()->solution().active_rows.size());
  st.counters["elastic"] = static_cast<double>(ltv->qp()->solution().elastic_rows.size());
}
BENCHMARK(BM_LtvMpcStep)->Args({10, 0})->Args({20, 0})->Args({20, 1})->Unit(benchmark::kMicrosecond);

}  // namespace

BENCHMARK_MAIN();
