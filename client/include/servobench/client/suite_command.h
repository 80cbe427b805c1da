// `servobench suite`: a standard set of scenarios (a suite file,
// server/scenario/suite.h) flown with each named controller, one table
// (docs/suite.md). Every quadrotor vehicle of every scenario gets the
// controller (server/scenario/controller_override.h); the rewritten
// scenario runs in-process through the `run` / `mc` code paths, or on a
// servobench-server as a `run` or `montecarlo` job (results stored there,
// comparable with `servobench results compare`).
//
// Cells (the numbers behind them are in the JSON):
//   run (unit: vehicle; a segment is one (vehicle, mission segment)):
//     success     converged vehicles / vehicles (vehicle status, metrics.h)
//     settle p50  nearest-rank p50 over the segments that settled (metrics.h
//                 Percentile); segments that never settled are left out and counted
//     steady p50  the same over the segments' steady_state_px (finite ones)
//     max tilt    max over the vehicles of max_tilt_deg
//     solve p99   max over the vehicles with a solver (solver.count > 0) of
//                 their solve-time p99; "-" when no vehicle has one
//   Monte Carlo (unit: trial, as `servobench mc` reduces it, mc_stats.h TrialOutcome:
//   per trial the max over its vehicles and segments):
//     success     successful trials / trials, with the 95% Wilson interval
//     settle p50, steady p50, max tilt, solve p99: the summary's p50 over
//                 the trials (finite values only), exactly what `mc` prints
//   A scenario with kinematic vehicles only is flown once (no controller
//   applies) and shown under the pseudo-controller "(kinematic)".
#pragma once

#include <filesystem>
#include <limits>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json_fwd.hpp>

#include "servobench/server/engine/metrics.h"

namespace servobench::client {

inline constexpr const char* kDefaultSuite = "scenarios/suites/default.yaml";
inline constexpr const char* kKinematicController = "(kinematic)";

struct SuiteCommandOptions {
  std::filesystem::path suite;            // empty: kDefaultSuite in the working directory
  std::vector<std::string> controllers;   // --controller TYPE[:PARAMS]; empty: the suite file's
  std::string server;                     // --server HOST:PORT; empty: in-process
  std::string token;                      // from --token-file
  std::optional<int> trials;              // --trials: every Monte Carlo scenario
  int jobs = 0;                           // --jobs: Monte Carlo worker threads in-process (0: all cores)
  std::filesystem::path json;             // --json: the table as JSON
  bool quiet = false;                     // -q: no progress on stderr (the table is still printed)
  // --plugin: loaded before the suite is read (plugins.h); with --server, for
  // the local check only (the server has its own, --plugin-dir).
  std::vector<std::filesystem::path> plugins;
};

// Exit codes: 0 every (scenario, controller) ran (failed vehicles and
// trials are results), 2 bad input (a plugin, the suite, a --controller, a scenario
// that does not load with a controller: every such error is printed before
// anything runs) or a job the server refused, 1 a job failed on the server
// or --json cannot be written, 3 connection problem, 130 Ctrl-C (remote
// jobs cancelled).
int SuiteCommand(const SuiteCommandOptions& options);

// One cell of the table: a scenario flown with one controller.
struct SuiteCell {
  static constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
  bool montecarlo = false;
  int count = 0;                  // vehicles (run) or trials (Monte Carlo)
  int successes = 0;              // converged vehicles or successful trials
  double ci_low = kNaN, ci_high = kNaN;  // Monte Carlo: 95% Wilson interval
  double settle_p50_s = kNaN;
  int settle_count = 0;           // segments or trials the settle p50 is over
  int never_settled = 0;          // left out of it
  double steady_p50_px = kNaN;
  double max_tilt_deg = kNaN;
  double solve_p99_us = kNaN;     // NaN: no solver
};
// The cell of a run's metrics, and of a Monte Carlo summary's JSON
// (ToJson(MonteCarloSummary); its first variant).
[[nodiscard]] SuiteCell CellFromRun(const server::RunMetrics& metrics);
[[nodiscard]] SuiteCell CellFromMonteCarloJson(const nlohmann::json& summary);
// The printed cells: success, settle, steady, tilt, solve ("-" for none).
struct SuiteCellText {
  std::string success, settle, steady, tilt, solve;
};
[[nodiscard]] SuiteCellText FormatCell(const SuiteCell& cell);

}  // namespace servobench::client
