// `servobench mc`: a scenario's Monte Carlo trials and variants
// (server/mc_runner.h), in-process on K threads, with progress (trials done,
// success so far, ETA) and the summary, JSON, per-trial and sensitivity CSVs and plots.
#pragma once

#include <filesystem>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "servobench/common/result.h"

namespace servobench::client {

struct McCommandOptions {
  std::filesystem::path scenario;
  std::optional<int> trials;
  int jobs = 0;                       // 0: all cores
  std::filesystem::path json;
  std::filesystem::path csv;
  std::filesystem::path sensitivity_csv;  // the indices of every variant and metric (WriteSensitivityCsv)
  std::filesystem::path plots_dir;
  bool quiet = false;
  std::vector<std::filesystem::path> plugins;  // --plugin: loaded before the scenario is read (plugins.h)
};
// 0 when the trials ran (failed trials are results), 2 on bad input, 1 when an output cannot be written.
int McCommand(const McCommandOptions& options);

// The progress of `mc` on stderr (runs done, successes, ETA): a rewritten
// line on a terminal, a line per 10% otherwise. With several variants a run
// is one trial of one variant, and the line says so ("120 / 200 runs (40
// trials x 5 variants)"). For McRunOptions::progress.
std::function<void(int, int, int)> McProgressPrinter(int variants = 1);

// For `servobench run SCENARIO --trial I [--variant NAME]`: the YAML of that
// trial (or of the scenario without its montecarlo/variants sections when
// trial is empty). On bad input, an Error naming the file or --variant.
Result<std::string> ScenarioTextForRun(const std::filesystem::path& scenario, std::optional<int> trial,
                                       const std::string& variant);

}  // namespace servobench::client
