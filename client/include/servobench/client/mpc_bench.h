// `servobench bench mpc`: the standard closed-loop solve-time set for the MPC.
//
// The Sec. IV-A vehicle (m = 1.5 kg, M = diag(0.034, 0.046, 0.098), a_l =
// 0.25 m, h = 0.01 s, Q_x = diag(100,100,100,1,...), Q_u = diag(2,2,2,1)):
// K seeds, each a closed loop of `steps` solves on the discrete linear model
// (15) from a velocity error drawn uniformly in [-1, 1]^3 m/s towards hover,
// warm-started, one thread. The set is deterministic, so running it R times
// and keeping each solve's fastest time removes the host's random stalls.
//
// When a solve does not return `solved` (e.g. the infeasible terminal
// equality), the loop applies a fallback so it can go on: the solution of the
// same problem with the `soft` terminal, else the previous plan shifted by one
// step, else hover. The fallback's time is not part of the solve statistics.
#pragma once

#include <functional>
#include <map>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "servobench/common/result.h"
#include "servobench/controllers/mpc_qp.h"

namespace servobench::client {

struct MpcBenchConfig {
  int horizon = 10;
  controllers::TerminalConstraint terminal = controllers::TerminalConstraint::kRiccati;
  int seeds = 20;
  int steps = 300;
  int repeat = 1;
  bool warm_start = true;
  double max_velocity_error_mps = 1.0;

  [[nodiscard]] Status Validate() const;
  // The vehicle and weights of the standard set.
  static controllers::QuadrotorParams Vehicle();
  static controllers::MpcOptions Options(const MpcBenchConfig& config);
};

struct SolveStats {
  double min = 0, p50 = 0, mean = 0, p99 = 0, max = 0;
};
SolveStats ComputeStats(std::vector<double> values);

struct MpcBenchRecord {  // one solve of the set (its fastest repeat)
  controllers::State x0;
  controllers::MpcSolution::Status status;
  int iterations;
  double solve_us;
  controllers::Input du0;      // the plan's first input (the fallback's, if the solve failed)
  double objective;
};

struct MpcBenchReport {
  MpcBenchConfig config;
  SolveStats solve_us;
  double iterations_mean = 0.0;
  std::map<std::string, int> status_counts;  // every status, zeros included
  int solves = 0;
  int constrained_solves = 0;       // solves that needed active-set iterations
  int fallbacks = 0;
  SolveStats solve_us_feasible;     // solves that returned `solved`
  SolveStats solve_us_infeasible;   // solves that returned `infeasible` (zeros if none)
  std::vector<MpcBenchRecord> records;  // filled when requested
};

// Runs the set. `progress(done, total)` is called now and then (may be empty).
// Fails with an Error naming the option when the configuration is invalid.
Result<MpcBenchReport> RunMpcBench(const MpcBenchConfig& config, bool keep_records,
                                   const std::function<void(int, int)>& progress = {});

// The report as JSON: horizon, terminal, solve_us.{min,p50,mean,p99,max},
// iterations_mean, status_counts, and the configuration and extra counts.
nlohmann::json ToJson(const MpcBenchReport& report);

}  // namespace servobench::client
