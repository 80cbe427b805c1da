// `run`, `mc`, `controllers`, `schema` (cli_commands.h).
#include "cli_commands.h"

#include <cstdint>
#include <cstdio>
#include <fstream>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "servobench/client/mc_command.h"
#include "servobench/client/plugins.h"
#include "servobench/client/run_command.h"
#include "servobench/server/scenario/schema.h"
#include "servobench/server/scenario/text_file.h"

#ifdef SERVOBENCH_HAVE_SERVER
namespace servobench::cli {
namespace {

// `schema`: the field tables of scenario, Monte Carlo, model and suite files.
int SchemaCommand(const std::string& block_name, const std::string& update) {
  namespace schema = servobench::server::schema;
  if (!update.empty()) {
    const servobench::Result<std::string> text = servobench::server::ReadTextFile(update);
    if (!text) {
      std::fprintf(stderr, "error: --update: cannot read '%s': %s\n", update.c_str(), text.error().message.c_str());
      return 2;
    }
    const servobench::Result<std::string> updated = schema::UpdateSchemaSections(*text);
    if (!updated) {
      std::fprintf(stderr, "error: %s: %s\n", update.c_str(), updated.error().message.c_str());
      return 2;
    }
    if (*updated == *text) return 0;
    std::ofstream out(update, std::ios::binary);
    out << *updated;
    if (!out) {
      std::fprintf(stderr, "error: --update: cannot write '%s'\n", update.c_str());
      return 1;
    }
    std::fprintf(stderr, "updated the schema tables of %s\n", update.c_str());
    return 0;
  }
  if (block_name.empty()) {
    std::printf("%s", schema::SchemaMarkdown().c_str());
    return 0;
  }
  const schema::Block* block = schema::FindBlock(block_name);
  if (block == nullptr) {
    std::string names;
    for (const auto* list : {&schema::SchemaBlocks(), &schema::SuiteBlocks()})
      for (const schema::Block* b : *list) names += (names.empty() ? "" : ", ") + std::string(b->name);
    std::fprintf(stderr, "error: --block: unknown block '%s'; blocks: %s\n", block_name.c_str(), names.c_str());
    return 2;
  }
  std::printf("%s", schema::BlockMarkdown(*block).c_str());
  return 0;
}

}  // namespace

// `--plugin LIB.so` (repeatable) of the commands that read a scenario.
void AddPluginOption(CLI::App* command, std::vector<std::filesystem::path>& plugins) {
  command->add_option("--plugin", plugins,
                      "Load controller types from a plugin (a .so built against this servobench's headers) before "
                      "the scenario is read; repeatable. A scenario then names a type as controller: {type: NAME, "
                      "params: {...}}. `servobench controllers --plugin LIB.so` lists the types; docs/controllers.md")
      ->type_name("LIB.so")
      ->allow_extra_args(false);
}

// `controllers`: the controller types a scenario can name.
void AddControllersCommand(CLI::App& app, int& rc) {
  const auto plugins = std::make_shared<std::vector<std::filesystem::path>>();
  auto* controllers = app.add_subcommand(
      "controllers",
      "List the controller types a scenario can name (controller: {type: NAME}): the built-ins, those of the\n"
      "plugins given with --plugin, and `remote`, with the command level each outputs and a one-line summary.\n"
      "Writing a controller: docs/controllers.md.\n"
      "Example: servobench controllers --plugin build/examples/plugin_ibvs_pd/libservobench_ibvs_pd.so");
  AddPluginOption(controllers, *plugins);
  controllers->callback([plugins, &rc] {
    if (const servobench::Status loaded = servobench::client::LoadPlugins(*plugins); !loaded) {
      std::fprintf(stderr, "error: %s\n", loaded.error().message.c_str());
      rc = 2;
      return;
    }
    std::printf("%s", servobench::client::FormatControllerTypes().c_str());
  });
}

void AddSchemaCommand(CLI::App& app, int& rc) {
  struct Options {
    std::string block;
    std::string update;
  };
  const auto o = std::make_shared<Options>();
  auto* schema = app.add_subcommand(
      "schema",
      "Print the keys of every map of a scenario, its montecarlo/variants sections, a model file and a suite file\n"
      "as Markdown tables: key, type, unit, default, accepted range or values, meaning. These tables are the ones\n"
      "the loader reads against (an unknown key, a value out of range are errors that quote them), and the ones\n"
      "scenarios/README.md and docs/suite.md show between <!-- schema:NAME --> markers.\n"
      "Example: servobench schema --block vehicles[i].camera\n"
      "         servobench schema --update scenarios/README.md   (after changing a table)");
  schema->add_option("--block", o->block, "Print one block's table only (its name as in the headings)");
  schema->add_option("--update", o->update, "Rewrite the marked tables of this Markdown file instead of printing")
      ->check(CLI::ExistingFile);
  schema->callback([o, &rc] { rc = SchemaCommand(o->block, o->update); });
}

// `run`: fly a scenario in-process.
void AddRunCommand(CLI::App& app, int& rc) {
  struct Options {
    servobench::client::RunCommandOptions run_options;
    std::uint64_t seed = 0;
    int run_threads = 0;
    int trial = 0;
  };
  const auto o = std::make_shared<Options>();
  auto* run = app.add_subcommand(
      "run",
      "Fly a scenario in-process: every vehicle's camera, IBVS law, MPC (or PID) and Bullet physics, tick by tick.\n"
      "Prints per vehicle and per mission segment: status, settle time, steady-state image error, max tilt and the\n"
      "MPC solve times. Exit 0 when the run completed (a vehicle that failed is a result), 2 on bad input.\n"
      "Example: servobench run scenarios/paper_sim.yaml --json out.json --plots plots/\n"
      "Scenario schema: scenarios/README.md");
  run->add_option("scenario", o->run_options.scenario, "Scenario YAML file")->required()->check(CLI::ExistingFile);
  run->add_option("--json", o->run_options.json, "Write the metrics (the result contract, docs/architecture.md) as JSON to FILE");
  run->add_option("--csv", o->run_options.csv_dir, "Write the time series, one CSV per vehicle, into DIR");
  run->add_option("--plots", o->run_options.plots_dir,
                  "Write PNG plots into DIR: feature errors, velocity vs reference, image-plane tracks, path");
  run->add_option("--video", o->run_options.video_dir,
                  "Write one camera video per vehicle into DIR (MP4 via FFmpeg, else MJPG AVI): the rendered frames "
                  "(camera.render) or a synthetic view of the projected points, with detected corners, goals, error "
                  "vectors, time, segment and status");
  run->add_option("--video-rate", o->run_options.video_rate_hz,
                  "Video frames per simulated second (default 25; the video plays in real time)")
      ->check(CLI::Range(1e-3, 1000.0));
  run->add_option("--video-scale", o->run_options.video_scale, "Video size relative to the camera image, (0, 1] (default 1)")
      ->check(CLI::Range(1e-3, 1.0));
  run->add_option("--log", o->run_options.log,
                  "Write the flight log CSV (docs/identification.md) to FILE; with several vehicles FILE_<vehicle>.csv");
  auto* seed_option = run->add_option("--seed", o->seed, "Override the scenario's seed (noise, dropout)");
  auto* threads_option = run->add_option("--threads", o->run_threads,
                                         "Worker threads for perception and control (0: automatic, one per 16 vehicles up to the cores; default: the "
                                         "scenario's). Results do not depend on it")
                             ->check(CLI::Range(0, 256));
  run->add_flag("--quiet,-q", o->run_options.quiet, "Do not print the table");
  auto* trial_option = run->add_option("--trial", o->trial,
                                       "Run trial I of the scenario's montecarlo section exactly as `servobench mc` "
                                       "ran it (the same seed and sampled values, either design), with full outputs")
                           ->check(CLI::Range(0, 100000000));
  run->add_option("--variant", o->run_options.variant, "With --trial: the variant (default: the first)");
  AddPluginOption(run, o->run_options.plugins);
  run->callback([=, &rc] {
    if (trial_option->count() > 0) o->run_options.trial = o->trial;
    if (seed_option->count() > 0) o->run_options.seed = o->seed;
    if (threads_option->count() > 0) o->run_options.threads = o->run_threads;
    rc = servobench::client::RunScenarioCommand(o->run_options);
  });
}

// `mc`: Monte Carlo robustness, in parallel.
void AddMcCommand(CLI::App& app, int& rc) {
  struct Options {
    servobench::client::McCommandOptions mc_options;
    int mc_trials = 0;
  };
  const auto o = std::make_shared<Options>();
  auto* mc = app.add_subcommand(
      "mc",
      "Monte Carlo robustness: every trial of the scenario's montecarlo section for every variant, in parallel.\n"
      "Trial i is the same for every variant (paired comparison). Design random: trial i uses seed base_seed + i\n"
      "for every draw. Design sobol_saltelli: its sampled values are its point of the Saltelli design (scrambled\n"
      "Sobol' points, matrices A, B, AB_j) and its noise seed is base_seed + 2 s (+ 1 in matrix B) for its base\n"
      "sample s, so the trials of one base sample share their noise. Any trial can be replayed alone:\n"
      "servobench run SCENARIO --trial i [--variant NAME]. Results do not depend on --jobs. Prints per variant the success rate with its 95% interval, p5/p50/p95 of settle time, steady-state\n"
      "error, max tilt and solve times, the failures by status, the 5 worst trials, paired comparisons, and\n"
      "which sampled field explains each metric (design random: correlation ratio; sobol_saltelli: Sobol' indices).\n"
      "Example: servobench mc scenarios/mc_robustness.yaml --trials 200 --jobs 2 --json mc.json --plots mc/");
  mc->add_option("scenario", o->mc_options.scenario, "Scenario YAML with a montecarlo section")
      ->required()
      ->check(CLI::ExistingFile);
  auto* mc_trials_option = mc->add_option("--trials", o->mc_trials, "Number of trials (default: the scenario's)")
                               ->check(CLI::Range(1, 10000000));
  mc->add_option("--jobs", o->mc_options.jobs, "Worker threads (0: all cores)")->check(CLI::Range(0, 1024))->capture_default_str();
  mc->add_option("--json", o->mc_options.json, "Write the summary JSON to FILE");
  mc->add_option("--csv", o->mc_options.csv, "Write one row per trial and variant (with the sampled values) to FILE");
  mc->add_option("--sensitivity-csv", o->mc_options.sensitivity_csv,
                 "Write the sensitivity indices (one row per variant, metric and sampled field) to FILE");
  mc->add_option("--plots", o->mc_options.plots_dir,
                 "Write box plots, success rates, sensitivity bars and scatter plots into DIR");
  mc->add_flag("--quiet,-q", o->mc_options.quiet, "Do not print the summary");
  AddPluginOption(mc, o->mc_options.plugins);
  mc->callback([=, &rc] {
    if (mc_trials_option->count() > 0) o->mc_options.trials = o->mc_trials;
    rc = servobench::client::McCommand(o->mc_options);
  });
}

}  // namespace servobench::cli
#endif  // SERVOBENCH_HAVE_SERVER
