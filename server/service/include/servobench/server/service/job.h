// One job of the service, independent of sockets: check a submitted
// scenario against the server's limits, and run it to the metrics JSON.
// `servobench run --json` and a `submit` to the server produce their
// metrics through the same RunToMetrics(), which is what makes a remote
// result identical to a local one for the same scenario and seed (every
// field but the wall-clock ones: wall_time_s, realtime_factor and the
// solver's solve_us timings, which measure the machine).
#pragma once

#include <atomic>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <optional>
#include <string>

#include <nlohmann/json_fwd.hpp>

#include "servobench/common/result.h"
#include "servobench/server/engine/episode.h"
#include "servobench/server/scenario/scenario.h"

namespace servobench::server {

struct JobLimits {
  std::size_t max_scenario_bytes = 1u << 20;  // YAML text
  int max_vehicles = 200;
  double max_duration_s = 3600.0;             // longest mission, simulated seconds
  int max_trials = 100000;                    // Monte Carlo

  [[nodiscard]] Status Validate() const;
};

enum class JobCheckError { kNone, kScenarioInvalid, kLimitExceeded };

struct JobCheck {
  std::optional<Scenario> scenario;
  JobCheckError error_kind = JobCheckError::kNone;
  std::string error;  // names the field or the limit, e.g. "scenario: 250 vehicles, the limit is 200 (--max-vehicles)"
};

// Parses (strictly, see scenario.h) and checks the limits.
[[nodiscard]] JobCheck CheckScenario(const std::string& yaml_text, const JobLimits& limits);

// Runs the episode and returns its metrics as JSON, computed online with no
// time series kept (EpisodeOptions::metrics; the same numbers as
// ComputeMetrics on the series, in memory flat in flight time). *cancelled is
// set when options.cancel stopped it early (the metrics then cover the part
// that ran). The Error of RunEpisode when the scenario cannot fly.
[[nodiscard]] Result<nlohmann::json> RunToMetrics(const Scenario& scenario, const EpisodeOptions& options,
                                                  bool* cancelled = nullptr);

// The metrics without the fields that measure the machine rather than the
// flight (wall_time_s, realtime_factor, threads, every solver.solve_us):
// what must be identical between a local run, a server job and a rerun.
[[nodiscard]] nlohmann::json DeterministicMetrics(nlohmann::json metrics);

}  // namespace servobench::server
