// Internal to report/: the sensitivity plots of a Monte Carlo run (the
// bar charts of the indices and the scatter grids; mc_stats.h lists them),
// as a part of the gnuplot script mc_plots.cc runs.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include "servobench/server/engine/mc_stats.h"

namespace servobench::server::internal {

struct PlotPart {
  std::vector<std::filesystem::path> files;  // what the script writes
  std::string script;
};

[[nodiscard]] PlotPart SensitivityPlots(const MonteCarloSummary& summary, const std::vector<TrialOutcome>& outcomes,
                                        const std::filesystem::path& dir);

}  // namespace servobench::server::internal
