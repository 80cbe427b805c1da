// The result contract as JSON: the metrics of a run (servobench run --json,
// the service's results) and the Monte Carlo trial records and summaries.
// Names are stable (docs/architecture.md#metrics); a non-finite number is
// written as null and read back as NaN.
#pragma once

#include <nlohmann/json_fwd.hpp>

#include "servobench/server/engine/mc_stats.h"
#include "servobench/server/engine/metrics.h"

namespace servobench::server {

// The run metrics as JSON (names: docs/architecture.md, "Metrics"); non-finite numbers are null.
[[nodiscard]] nlohmann::json ToJson(const RunMetrics& metrics);

// The inverse of ToJson (for metrics that came back from a server or a
// stored result): ToJson(MetricsFromJson(j)) == j for any j ToJson wrote,
// except num_ticks, which the JSON does not carry. Missing or mistyped
// fields read as 0 / NaN / empty rather than throwing.
[[nodiscard]] RunMetrics MetricsFromJson(const nlohmann::json& json);

[[nodiscard]] nlohmann::json ToJson(const TrialOutcome& outcome);
[[nodiscard]] TrialOutcome TrialOutcomeFromJson(const nlohmann::json& json);  // missing fields: defaults / NaN
[[nodiscard]] nlohmann::json ToJson(const MonteCarloSummary& summary);

}  // namespace servobench::server
