// Files a Monte Carlo run writes: the per-trial and sensitivity CSVs and the summary plots
// (gnuplot, like the run plots of outputs.h).
#pragma once

#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "servobench/common/result.h"
#include "servobench/server/engine/mc_stats.h"

namespace servobench::server {

// Creates the parent directory. ok on success, else an Error naming the path.
[[nodiscard]] Status WriteTrialsCsv(const std::vector<TrialOutcome>& outcomes,
                                                       const std::vector<std::string>& variant_names,
                                                       const std::filesystem::path& file);

// The sensitivity of every variant and metric, one row per field in rank
// order (docs/montecarlo.md, "Outputs"); creates the parent directory.
[[nodiscard]] Status WriteSensitivityCsv(const MonteCarloSummary& summary,
                                                            const std::filesystem::path& file);

[[nodiscard]] Status WriteMonteCarloPlots(const MonteCarloSummary& summary,
                                                             const std::vector<TrialOutcome>& outcomes,
                                                             const std::filesystem::path& dir);

}  // namespace servobench::server
