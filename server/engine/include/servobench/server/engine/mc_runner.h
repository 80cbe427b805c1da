// Monte Carlo runner: every trial of every variant of a scenario, on a pool
// of `jobs` threads, one episode per thread (no shared mutable state), each
// trial reduced to a TrialOutcome as soon as it ends (no time series kept:
// memory stays flat in the number of trials).
//
// Determinism: trial i of variant v is ExpandTrial(spec, base, i, v) (its
// seed and draws fixed by i, in either design) run with one thread, so its outcome is the
// same for any `jobs`, on the server, and for `servobench run --trial i`;
// the accumulator sorts before summarizing, so the summary is too (except
// the wall-clock solve times, which measure the machine).
#pragma once

#include <atomic>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "servobench/server/engine/episode.h"
#include "servobench/server/engine/mc_stats.h"
#include "servobench/server/scenario/montecarlo.h"

namespace servobench::server {

struct McRunOptions {
  std::optional<int> trials;   // overrides spec.trials
  int first_trial = 0;         // run trials [first_trial, first_trial + trials): for splitting across processes (MPI)
  int jobs = 1;                // worker threads (0: hardware concurrency)
  // Called on the calling thread after each finished trial: (done, total, successes so far).
  std::function<void(int, int, int)> progress;
  const std::atomic<bool>* cancel = nullptr;
  // Scenarios with remote vehicles (controller type remote): the controllers
  // of trial (trial, variant), asked for just before it runs. When set, the
  // trials run one after another on one worker, in trial-major order (one
  // client serves them on one connection); results do not depend on it.
  std::function<RemoteControllers*(int trial, int variant)> remote;
};

struct McRunResult {
  MonteCarloSummary summary;
  std::vector<TrialOutcome> outcomes;  // sorted by (variant, trial)
  bool cancelled = false;
};

// Runs and summarizes. A trial whose scenario the runner rejects becomes an
// outcome with status "error" and the message as reason (never an abort).
[[nodiscard]] McRunResult RunMonteCarlo(const MonteCarloSpec& spec, const std::string& base_yaml,
                                        const std::string& scenario_name, const McRunOptions& options);

// One trial alone (what a worker does), for `run --trial` and tests.
// `remote` drives the trial's remote vehicles (null: such a trial is an "error" outcome).
[[nodiscard]] TrialOutcome RunTrial(const MonteCarloSpec& spec, const std::string& base_yaml, int trial, int variant,
                                    RemoteControllers* remote = nullptr);

}  // namespace servobench::server
