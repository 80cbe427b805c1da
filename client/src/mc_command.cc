#include "servobench/client/mc_command.h"

#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <fstream>
#include <memory>
#include <sstream>

#include <nlohmann/json.hpp>

#include "servobench/client/plugins.h"
#include "servobench/client/run_command.h"
#include "servobench/server/engine/mc_runner.h"
#include "servobench/server/scenario/montecarlo.h"
#include "servobench/server/scenario/text_file.h"
#include "servobench/server/report/metrics_json.h"
#include "servobench/server/report/tables.h"
#include "servobench/server/report/mc_outputs.h"

namespace servobench::client {
Result<std::string> ScenarioTextForRun(const std::filesystem::path& scenario, std::optional<int> trial,
                                       const std::string& variant) {
  const Result<std::string> text = server::ReadTextFile(scenario);
  if (!text) return Error(scenario.string() + ": cannot read the file: " + text.error().message);
  server::MonteCarloLoad mc = server::ParseMonteCarlo(*text, scenario.parent_path());
  if (!mc.spec) return Error(scenario.string() + ": " + mc.error);
  if (!trial) return std::move(mc.base_yaml);
  int v = 0;
  if (!variant.empty()) {
    v = -1;
    std::string names;
    for (std::size_t i = 0; i < mc.spec->variants.size(); ++i) {
      if (mc.spec->variants[i].name == variant) v = static_cast<int>(i);
      names += (i ? ", " : "") + mc.spec->variants[i].name;
    }
    if (v < 0) {
      return Error("--variant: no variant '" + variant + "' in " + scenario.string() +
                   "; variants: " + (names.empty() ? std::string("(none)") : names));
    }
  }
  Result<server::TrialScenario> expanded = server::ExpandTrial(*mc.spec, mc.base_yaml, *trial, v);
  if (!expanded) return Error(scenario.string() + ": " + expanded.error().message);
  return std::move(expanded->yaml);
}

std::function<void(int, int, int)> McProgressPrinter(int variants) {
  const bool tty = isatty(STDERR_FILENO);
  const auto start = std::chrono::steady_clock::now();
  auto last_decile = std::make_shared<int>(0);
  return [tty, start, last_decile, variants](int done, int total, int successes) {
    const double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    const double eta = done > 0 ? elapsed * (total - done) / done : 0.0;
    // The runs are trials x variants; with one variant they are the trials.
    const std::string unit = variants > 1 ? "runs (" + std::to_string(total / variants) + " trials x " +
                                                std::to_string(variants) + " variants)"
                                          : std::string("trials");
    if (tty) {
      std::fprintf(stderr, "\r  %d / %d %s, %d succeeded (%.0f%%), ETA %.0f s   ", done, total, unit.c_str(),
                   successes, 100.0 * successes / std::max(done, 1), eta);
      if (done == total) std::fprintf(stderr, "\r\033[K");
    } else if (done * 10 / total > *last_decile) {
      *last_decile = done * 10 / total;
      std::fprintf(stderr, "  %d / %d %s, %d succeeded, ETA %.0f s\n", done, total, unit.c_str(), successes, eta);
    }
  };
}

int McCommand(const McCommandOptions& options) {
  if (const Status loaded = LoadPlugins(options.plugins); !loaded) {
    std::fprintf(stderr, "error: %s\n", loaded.error().message.c_str());
    return 2;
  }
  const Result<std::string> text = server::ReadTextFile(options.scenario);
  if (!text) {
    std::fprintf(stderr, "error: %s: cannot read the file: %s\n", options.scenario.string().c_str(),
                 text.error().message.c_str());
    return 2;
  }
  server::MonteCarloLoad mc = server::ParseMonteCarlo(*text, options.scenario.parent_path());
  if (!mc.spec) {
    std::fprintf(stderr, "error: %s: %s\n", options.scenario.string().c_str(), mc.error.c_str());
    return 2;
  }
  server::ScenarioLoad base = server::ParseScenario(mc.base_yaml);
  if (!base.scenario) {
    std::fprintf(stderr, "error: %s: %s\n", options.scenario.string().c_str(), base.error.c_str());
    return 2;
  }
  std::string name = base.scenario->name.empty() ? options.scenario.stem().string() : base.scenario->name;
  server::McRunOptions run;
  run.trials = options.trials;
  run.jobs = options.jobs;
  // The cost, before the run (a Saltelli design multiplies the trials by k + 2).
  if (!options.quiet) std::fprintf(stderr, "%s\n", server::DescribeDesign(*mc.spec, run.trials.value_or(mc.spec->trials)).c_str());
  run.progress = McProgressPrinter(std::max<int>(1, static_cast<int>(mc.spec->variants.size())));
  const server::McRunResult result = server::RunMonteCarlo(*mc.spec, mc.base_yaml, name, run);
  if (!options.quiet) std::printf("%s", server::FormatSummary(result.summary).c_str());
  int rc = 0;
  if (!options.json.empty() && !WriteJsonFile(options.json, server::ToJson(result.summary))) rc = 1;
  std::vector<std::string> names;
  for (const auto& v : result.summary.variants) names.push_back(v);
  if (!options.csv.empty()) {
    if (Status e = server::WriteTrialsCsv(result.outcomes, names, options.csv); !e) {
      std::fprintf(stderr, "error: --csv: %s\n", e.error().message.c_str());
      rc = 1;
    }
  }
  if (!options.sensitivity_csv.empty()) {
    if (Status e = server::WriteSensitivityCsv(result.summary, options.sensitivity_csv); !e) {
      std::fprintf(stderr, "error: --sensitivity-csv: %s\n", e.error().message.c_str());
      rc = 1;
    }
  }
  if (!options.plots_dir.empty()) {
    if (Status e = server::WriteMonteCarloPlots(result.summary, result.outcomes, options.plots_dir); !e) {
      std::fprintf(stderr, "error: --plots: %s\n", e.error().message.c_str());
      rc = 1;
    }
  }
  return rc;
}

}  // namespace servobench::client
