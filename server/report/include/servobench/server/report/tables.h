// Readable text tables of a run's metrics and of a Monte Carlo summary (what
// the CLI prints).
#pragma once

#include <string>

#include "servobench/server/engine/mc_stats.h"
#include "servobench/server/engine/metrics.h"

namespace servobench::server {

// Readable table: per vehicle a summary row (status, max tilt, features lost,
// solver p50/p99) followed by one row per segment, aligned columns, the
// deciding reason last; then one run line (sim time, wall time, realtime factor).
[[nodiscard]] std::string FormatTable(const RunMetrics& metrics);

// Readable text: the design; per variant success rate [CI], p5/p50/p95s,
// failures, worst trials with seeds and sampled values, and the sensitivity
// (per metric the finding and the top fields); then the paired comparisons
// and one finding line per variant.
[[nodiscard]] std::string FormatSummary(const MonteCarloSummary& summary);

}  // namespace servobench::server
