// servobench-mc: the Monte Carlo trials of a scenario spread over MPI ranks.
//   mpirun -n R servobench-mc SCENARIO.yaml [--trials N] [--jobs K] [--json FILE] [--csv FILE] [--sensitivity-csv FILE]
// Rank r runs the trials [r N / R, (r + 1) N / R) (every variant of each) with
// K threads (default 1: one rank per core), then rank 0 gathers every
// outcome and writes. Each trial is the same deterministic computation
// wherever it runs (server/mc_runner.h), so the summary equals the
// single-process `servobench mc` one (except the wall-clock solve times).
#include <mpi.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <optional>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "servobench/controllers/controller.h"
#include "servobench/server/engine/mc_runner.h"
#include "servobench/server/plugin/plugin_loader.h"
#include "servobench/server/scenario/scenario.h"
#include "servobench/server/scenario/text_file.h"
#include "servobench/server/report/metrics_json.h"
#include "servobench/server/report/tables.h"
#include "servobench/server/report/mc_outputs.h"

namespace {

using nlohmann::json;
using servobench::server::TrialOutcome;

struct CommandLine {
  std::string scenario_path;
  std::optional<int> trials;
  int jobs = 1;
  std::string json_path;
  std::string csv_path;
  std::string sensitivity_csv_path;
  bool quiet = false;
  std::vector<std::filesystem::path> plugins;
};

void AddOptions(CLI::App& app, CommandLine& cli) {
  app.add_option("scenario", cli.scenario_path, "Scenario YAML with a montecarlo section")
      ->required()
      ->check(CLI::ExistingFile);
  app.add_option("--trials", cli.trials, "Number of trials (default: the scenario's)")->check(CLI::Range(1, 10000000));
  app.add_option("--jobs", cli.jobs, "Threads per rank")->check(CLI::Range(1, 1024))->capture_default_str();
  app.add_option("--json", cli.json_path, "Summary JSON (written by rank 0)");
  app.add_option("--csv", cli.csv_path, "Per-trial CSV (written by rank 0)");
  app.add_option("--sensitivity-csv", cli.sensitivity_csv_path, "Sensitivity indices CSV (written by rank 0)");
  app.add_flag("--quiet,-q", cli.quiet, "Do not print the summary");
  app.add_option("--plugin", cli.plugins,
                 "Load controller types from a plugin (.so) before the scenario is read, on every rank; repeatable "
                 "(as `servobench mc --plugin`, docs/controllers.md)")
      ->type_name("LIB.so")
      ->allow_extra_args(false);
}

// The plugins, then the Monte Carlo scenario (every rank does the same).
servobench::Result<servobench::server::MonteCarloLoad> Load(const CommandLine& cli) {
  for (const std::filesystem::path& plugin : cli.plugins) {
    const servobench::Result<servobench::server::LoadedPlugin> loaded =
        servobench::server::LoadPlugin(plugin, servobench::controllers::ControllerRegistry::Global());
    if (!loaded) return servobench::Error("--plugin: " + loaded.error().message);
  }
  const servobench::Result<std::string> text = servobench::server::ReadTextFile(cli.scenario_path);
  if (!text) return servobench::Error(cli.scenario_path + ": cannot read: " + text.error().message);
  servobench::server::MonteCarloLoad mc =
      servobench::server::ParseMonteCarlo(*text, std::filesystem::path(cli.scenario_path).parent_path());
  if (!mc.spec) return servobench::Error(cli.scenario_path + ": " + mc.error);
  return mc;
}

// Every rank's outcomes, concatenated in rank order on rank 0 (empty
// elsewhere). Sent as JSON: exact, shortest round-trip doubles.
std::vector<TrialOutcome> GatherOutcomes(const std::vector<TrialOutcome>& mine, int rank, int ranks) {
  json encoded = json::array();
  for (const auto& o : mine) encoded.push_back(servobench::server::ToJson(o));
  const std::string payload = encoded.dump();
  const int length = static_cast<int>(payload.size());
  std::vector<int> lengths(static_cast<std::size_t>(ranks));
  MPI_Gather(&length, 1, MPI_INT, lengths.data(), 1, MPI_INT, 0, MPI_COMM_WORLD);
  std::vector<int> offsets(static_cast<std::size_t>(ranks), 0);
  std::string all;
  if (rank == 0) {
    long long sum = 0;
    for (int r = 0; r < ranks; ++r) {
      offsets[static_cast<std::size_t>(r)] = static_cast<int>(sum);
      sum += lengths[static_cast<std::size_t>(r)];
    }
    all.resize(static_cast<std::size_t>(sum));
  }
  MPI_Gatherv(payload.data(), length, MPI_CHAR, rank == 0 ? all.data() : nullptr, lengths.data(), offsets.data(),
              MPI_CHAR, 0, MPI_COMM_WORLD);
  std::vector<TrialOutcome> outcomes;
  if (rank != 0) return outcomes;
  for (int r = 0; r < ranks; ++r) {
    const json part = json::parse(all.substr(static_cast<std::size_t>(offsets[static_cast<std::size_t>(r)]),
                                             static_cast<std::size_t>(lengths[static_cast<std::size_t>(r)])));
    for (const auto& j : part) outcomes.push_back(servobench::server::TrialOutcomeFromJson(j));
  }
  return outcomes;
}

// Rank 0: the summary printed and the asked-for files written. The exit status.
int Report(const CommandLine& cli, const servobench::server::MonteCarloSpec& spec, const std::string& name, int total,
           const std::vector<TrialOutcome>& outcomes, double wall_time_s, int ranks) {
  std::vector<std::string> names;
  for (const auto& v : spec.variants) names.push_back(v.name);
  if (names.empty()) names.push_back("baseline");
  servobench::server::MonteCarloAccumulator accumulator(name, names, total, servobench::server::AnalysisOf(spec));
  for (const TrialOutcome& o : outcomes) accumulator.Add(o);
  servobench::server::MonteCarloSummary summary = accumulator.Summarize();
  summary.wall_time_s = wall_time_s;
  summary.trials_per_second = wall_time_s > 0 ? total * static_cast<double>(names.size()) / wall_time_s : 0;
  if (!cli.quiet) std::printf("%s(%d ranks)\n", servobench::server::FormatSummary(summary).c_str(), ranks);
  int rc = 0;
  if (!cli.json_path.empty()) {
    std::ofstream out(cli.json_path);
    out << servobench::server::ToJson(summary).dump(2) << "\n";
    if (!out) {
      std::fprintf(stderr, "error: --json: cannot write '%s'\n", cli.json_path.c_str());
      rc = 1;
    }
  }
  if (!cli.sensitivity_csv_path.empty()) {
    if (servobench::Status e = servobench::server::WriteSensitivityCsv(summary, cli.sensitivity_csv_path); !e) {
      std::fprintf(stderr, "error: --sensitivity-csv: %s\n", e.error().message.c_str());
      rc = 1;
    }
  }
  if (!cli.csv_path.empty()) {
    if (servobench::Status e = servobench::server::WriteTrialsCsv(accumulator.Outcomes(), names, cli.csv_path); !e) {
      std::fprintf(stderr, "error: --csv: %s\n", e.error().message.c_str());
      rc = 1;
    }
  }
  return rc;
}

}  // namespace

int main(int argc, char** argv) {
  MPI_Init(&argc, &argv);
  int rank = 0;
  int ranks = 1;
  MPI_Comm_rank(MPI_COMM_WORLD, &rank);
  MPI_Comm_size(MPI_COMM_WORLD, &ranks);

  CLI::App app{"servobench-mc: Monte Carlo trials over MPI ranks (mpirun -n R servobench-mc SCENARIO.yaml ...).\n"
               "Same trials, same results as `servobench mc`; rank 0 gathers and writes."};
  CommandLine cli;
  AddOptions(app, cli);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int code = rank == 0 ? app.exit(e) : 0;
    MPI_Finalize();
    return code == 0 ? 0 : 2;
  }
  const servobench::Result<servobench::server::MonteCarloLoad> mc = Load(cli);
  if (!mc) {
    if (rank == 0) std::fprintf(stderr, "error: %s\n", mc.error().message.c_str());
    MPI_Finalize();
    return 2;
  }
  const servobench::server::MonteCarloSpec& spec = *mc->spec;
  servobench::server::ScenarioLoad base = servobench::server::ParseScenario(mc->base_yaml);
  const std::string name = base.scenario && !base.scenario->name.empty() ? base.scenario->name : cli.scenario_path;
  const int total = cli.trials.value_or(spec.trials);
  const int first = static_cast<int>(static_cast<long long>(total) * rank / ranks);
  const int last = static_cast<int>(static_cast<long long>(total) * (rank + 1) / ranks);

  if (rank == 0 && !cli.quiet) std::fprintf(stderr, "%s\n", servobench::server::DescribeDesign(spec, total).c_str());
  const double t0 = MPI_Wtime();
  servobench::server::McRunOptions options;
  options.first_trial = first;
  options.trials = last - first;
  options.jobs = cli.jobs;
  std::vector<TrialOutcome> mine;
  if (last > first) mine = servobench::server::RunMonteCarlo(spec, mc->base_yaml, name, options).outcomes;
  const std::vector<TrialOutcome> all = GatherOutcomes(mine, rank, ranks);
  const int rc = rank == 0 ? Report(cli, spec, name, total, all, MPI_Wtime() - t0, ranks) : 0;
  MPI_Finalize();
  return rc;
}
