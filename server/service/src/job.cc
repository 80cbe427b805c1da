#include "servobench/server/service/job.h"

#include <sstream>

#include <nlohmann/json.hpp>

#include "servobench/server/engine/metrics.h"
#include "servobench/server/report/metrics_json.h"

namespace servobench::server {

Status JobLimits::Validate() const {
  if (max_scenario_bytes < 1) return Error("limits.max_scenario_bytes: must be >= 1, got 0");
  if (max_vehicles < 1) return Error("limits.max_vehicles: must be >= 1, got " + std::to_string(max_vehicles));
  if (!(max_duration_s > 0.0)) return Error("limits.max_duration_s: must be > 0, got " + std::to_string(max_duration_s));
  if (max_trials < 1) return Error("limits.max_trials: must be >= 1, got " + std::to_string(max_trials));
  return {};
}

JobCheck CheckScenario(const std::string& yaml_text, const JobLimits& limits) {
  JobCheck check;
  if (yaml_text.size() > limits.max_scenario_bytes) {
    check.error_kind = JobCheckError::kLimitExceeded;
    check.error = "scenario: " + std::to_string(yaml_text.size()) + " bytes, the limit is " +
                  std::to_string(limits.max_scenario_bytes) + " (--max-scenario-bytes)";
    return check;
  }
  ScenarioLoad load = ParseScenario(yaml_text);
  if (!load.scenario) {
    check.error_kind = JobCheckError::kScenarioInvalid;
    check.error = load.error;
    return check;
  }
  const int vehicles = static_cast<int>(load.scenario->vehicles.size());
  if (vehicles > limits.max_vehicles) {
    check.error_kind = JobCheckError::kLimitExceeded;
    check.error = "scenario: " + std::to_string(vehicles) + " vehicles, the limit is " +
                  std::to_string(limits.max_vehicles) + " (--max-vehicles)";
    return check;
  }
  const double duration = load.scenario->DurationS();
  if (duration > limits.max_duration_s) {
    std::ostringstream os;
    os << "scenario: missions last " << duration << " s, the limit is " << limits.max_duration_s
       << " s (--max-duration-s)";
    check.error_kind = JobCheckError::kLimitExceeded;
    check.error = os.str();
    return check;
  }
  check.scenario = std::move(load.scenario);
  return check;
}

Result<nlohmann::json> RunToMetrics(const Scenario& scenario, const EpisodeOptions& options, bool* cancelled) {
  // A job returns its metrics only: they are computed online and no time
  // series is kept, so a job's memory does not grow with its flight.
  RunMetrics metrics;
  EpisodeOptions online = options;
  online.metrics = &metrics;
  online.keep_series = false;
  const Result<EpisodeRecording> recording = RunEpisode(scenario, online);
  if (!recording) return recording.error();
  if (cancelled != nullptr) {
    *cancelled = options.cancel != nullptr && options.cancel->load() &&
                 recording->sim_time_s + 0.5 * scenario.world.control_period_s < scenario.DurationS();
  }
  return ToJson(metrics);
}

nlohmann::json DeterministicMetrics(nlohmann::json metrics) {
  if (!metrics.is_object()) return metrics;
  metrics.erase("wall_time_s");
  metrics.erase("realtime_factor");
  metrics.erase("threads");
  if (metrics.contains("vehicles") && metrics["vehicles"].is_array()) {
    for (auto& v : metrics["vehicles"]) {
      if (v.contains("solver") && v["solver"].is_object()) v["solver"].erase("solve_us");
    }
  }
  return metrics;
}

}  // namespace servobench::server
