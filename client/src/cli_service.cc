// `suite`, the service commands and `fly` (cli_commands.h).
#include "cli_commands.h"

#include <cstdint>
#include <cstdio>
#include <memory>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "servobench/client/fly.h"
#include "servobench/client/mc_command.h"
#include "servobench/client/plugins.h"
#include "servobench/client/remote.h"
#include "servobench/client/run_command.h"
#include "servobench/client/suite_command.h"
#include "servobench/common/result.h"
#include "servobench/server/scenario/text_file.h"

#ifdef SERVOBENCH_HAVE_SERVER
namespace servobench::cli {
namespace {

// `--token-file FILE` of the service commands: the server's token is the
// file's first line; without the option, no token.
Result<std::string> TokenFromFile(const std::string& file) {
  if (file.empty()) return std::string();
  Result<std::string> line = servobench::server::ReadFirstLine(file);
  if (!line) return Error("--token-file: cannot read '" + file + "': " + line.error().message);
  return line;
}

// Bad input on the command line: the error on stderr, exit status 2.
int BadInput(const Error& error) {
  std::fprintf(stderr, "error: %s\n", error.message.c_str());
  return 2;
}

}  // namespace

// `suite`: a standard set of scenarios flown with each controller, one table.
void AddSuiteCommand(CLI::App& app, int& rc) {
  struct Options {
    servobench::client::SuiteCommandOptions suite_options;
    std::string token_file;
    int trials = 0;
  };
  const auto o = std::make_shared<Options>();
  auto* suite = app.add_subcommand(
      "suite",
      "Fly a standard set of scenarios with each controller and print one table: per scenario and controller the\n"
      "success rate, settle time p50 (s), steady-state error p50 (px), max tilt (deg) and solve time p99 (us).\n"
      "Every quadrotor vehicle of every scenario flies the controller (controller.type = TYPE, controller.params =\n"
      "PARAMS; its other controller keys stay); a Monte Carlo scenario keeps its montecarlo: trials and drops its\n"
      "variants:. A scenario with kinematic vehicles only is flown once, as controller \"(kinematic)\".\n"
      "Cells: a run counts converged vehicles / vehicles, settle and steady are p50 over the segments, max tilt and\n"
      "solve p99 the max over the vehicles; a Monte Carlo counts successful trials / trials [95% Wilson interval]\n"
      "and every other cell is the p50 over the trials that `servobench mc` prints.\n"
      "Suite file (YAML; paths relative to it; default scenarios/suites/default.yaml):\n"
      "  name: NAME                       (default: the file stem)\n"
      "  description: TEXT\n"
      "  controllers: [ibvs_mpc, \"ibvs_pd:{gain: 0.8}\", {type: T, params: {...}}]   (when no --controller)\n"
      "  scenarios: [../paper_sim.yaml, {file: ../mc_robustness.yaml, trials: 200, name: mc}]\n"
      "With --server each (scenario, controller) is a job on the server (kind run or montecarlo): results are\n"
      "stored there (servobench results list|compare); the job ids are in the table. Progress on stderr.\n"
      "A plugin's type needs --plugin LIB.so here (and, with --server, the plugin in the server's --plugin-dir).\n"
      "Exit 0 when everything ran, 2 bad input (all errors printed before anything flies), 1 a job failed or\n"
      "--json cannot be written, 3 connection problem. Details: docs/suite.md\n"
      "Example: servobench suite --controller ibvs_mpc --controller ibvs_pid --trials 50 --json suite.json");
  suite->add_option("suite", o->suite_options.suite, "Suite YAML file (default: scenarios/suites/default.yaml)")
      ->check(CLI::ExistingFile);
  suite->add_option("--controller", o->suite_options.controllers,
                    "TYPE[:PARAMS]: a controller type (servobench's registry) and optional params as a YAML flow "
                    "map, e.g. ibvs_pd:{gain: 0.8}; repeatable (default: the suite file's controllers)")
      ->type_name("TYPE[:PARAMS]")
      ->allow_extra_args(false);
  suite->add_option("--server", o->suite_options.server, "HOST:PORT of a servobench-server (default: in-process)");
  suite->add_option("--token-file", o->token_file, "File whose first line is the server's token");
  auto* trials_option = suite->add_option("--trials", o->trials, "Trials of every Monte Carlo scenario (default: the suite's, else the scenario's)")
                            ->check(CLI::Range(1, 10000000));
  suite->add_option("--jobs", o->suite_options.jobs, "Monte Carlo worker threads in-process (0: all cores)")
      ->check(CLI::Range(0, 1024))
      ->capture_default_str();
  suite->add_option("--json", o->suite_options.json,
                    "Write the table as JSON to FILE: per controller and scenario the printed cells and the numbers "
                    "(vehicles or trials, successes, Wilson bounds, p50s, job ids)");
  suite->add_flag("--quiet,-q", o->suite_options.quiet, "No progress on stderr (the table is still printed)");
  AddPluginOption(suite, o->suite_options.plugins);
  suite->callback([=, &rc] {
    if (trials_option->count() > 0) o->suite_options.trials = o->trials;
    Result<std::string> token = TokenFromFile(o->token_file);
    if (!token) {
      rc = BadInput(token.error());
      return;
    }
    o->suite_options.token = std::move(token).value();
    rc = servobench::client::SuiteCommand(o->suite_options);
  });
}

// `submit` without --server: the same run in-process (`run`, or `mc` with --mc).
int SubmitInProcess(const servobench::client::SubmitCommandOptions& submit) {
  if (submit.montecarlo) {
    servobench::client::McCommandOptions local;
    local.scenario = submit.scenario;
    local.json = submit.json;
    local.trials = submit.trials;
    local.quiet = submit.quiet;
    local.plugins = submit.plugins;
    return servobench::client::McCommand(local);
  }
  if (submit.detach) {
    std::fprintf(stderr, "error: --detach needs --server (an in-process run ends with this process)\n");
    return 2;
  }
  servobench::client::RunCommandOptions local;
  local.scenario = submit.scenario;
  local.json = submit.json;
  local.seed = submit.seed;
  local.quiet = submit.quiet;
  local.plugins = submit.plugins;
  return servobench::client::RunScenarioCommand(local);
}

void AddSubmitCommand(CLI::App& app, int& rc) {
  struct Options {
    servobench::client::SubmitCommandOptions submit_options;
    std::string token_file;
    std::uint64_t submit_seed = 0;
    int submit_trials = 0;
  };
  const auto o = std::make_shared<Options>();
  auto* submit = app.add_subcommand(
      "submit",
      "Run a scenario on a servobench-server and print the same table and metrics JSON as `servobench run`.\n"
      "Progress is shown on stderr; Ctrl-C cancels the remote job. Without --server it runs in-process.\n"
      "The scenario is checked here first; model files it names (controller.model: FILE) are read here and\n"
      "sent inline, since the server opens no file a client names. A scenario naming a plugin's controller type\n"
      "needs the plugin here too (--plugin, for that check) and in the server's --plugin-dir.\n"
      "Example: servobench submit scenarios/paper_sim.yaml --server 127.0.0.1:7878 --json out.json");
  submit->add_option("scenario", o->submit_options.scenario, "Scenario YAML file")->required()->check(CLI::ExistingFile);
  submit->add_option("--server", o->submit_options.server, "HOST:PORT of a servobench-server (default: in-process)");
  submit->add_option("--json", o->submit_options.json, "Write the metrics JSON to FILE");
  submit->add_flag("--detach", o->submit_options.detach,
                   "Print the job id and return at once; the job keeps running when this client goes away");
  auto* submit_seed_option = submit->add_option("--seed", o->submit_seed, "Override the scenario's seed");
  submit->add_option("--token-file", o->token_file, "File whose first line is the server's token");
  submit->add_flag("--quiet,-q", o->submit_options.quiet, "Do not print the table");
  submit->add_flag("--mc", o->submit_options.montecarlo,
                   "Submit as kind montecarlo: the scenario's trials and variants (see `servobench mc`)");
  auto* submit_trials_option =
      submit->add_option("--trials", o->submit_trials, "With --mc: number of trials")->check(CLI::Range(1, 10000000));
  AddPluginOption(submit, o->submit_options.plugins);
  submit->callback([=, &rc] {
    if (submit_seed_option->count() > 0) o->submit_options.seed = o->submit_seed;
    if (submit_trials_option->count() > 0) o->submit_options.trials = o->submit_trials;
    if (o->submit_options.server.empty()) {
      rc = SubmitInProcess(o->submit_options);
      return;
    }
    Result<std::string> token = TokenFromFile(o->token_file);
    if (!token) {
      rc = BadInput(token.error());
      return;
    }
    o->submit_options.token = std::move(token).value();
    rc = servobench::client::SubmitCommand(o->submit_options);
  });
}

// `status`, `cancel`, `result`: one job on a server.
void AddJobCommand(CLI::App& app, int& rc, const char* name, const char* help,
                   int (*fn)(const servobench::client::JobCommandOptions&)) {
  struct Options {
    servobench::client::JobCommandOptions job_options;
    std::string token_file;
  };
  const auto o = std::make_shared<Options>();
  auto* cmd = app.add_subcommand(name, help);
  cmd->add_option("job", o->job_options.job_id, "Job id (as `submit` printed it)")->required();
  cmd->add_option("--server", o->job_options.server, "HOST:PORT of the servobench-server")->required();
  cmd->add_option("--token-file", o->token_file, "File whose first line is the server's token");
  if (std::string(name) == "result") cmd->add_option("--json", o->job_options.json, "Write the metrics JSON to FILE");
  cmd->callback([=, &rc] {
    Result<std::string> token = TokenFromFile(o->token_file);
    if (!token) {
      rc = BadInput(token.error());
      return;
    }
    o->job_options.token = std::move(token).value();
    rc = fn(o->job_options);
  });
}

void AddResultsCommand(CLI::App& app, int& rc) {
  struct Options {
    servobench::client::ResultsCommandOptions results_options;
    std::string token_file;
  };
  const auto o = std::make_shared<Options>();
  auto* results = app.add_subcommand(
      "results",
      "Stored results on a server: list, show ID, compare ID ID, resubmit ID.\n"
      "resubmit runs a stored job (any state) again as a new job: its stored scenario text, kind and options\n"
      "(seed, trials), so a finished run gives the same metrics. It is followed like `submit` (progress on\n"
      "stderr, the table, --json FILE; Ctrl-C cancels it) unless --detach, which prints the new id and returns.\n"
      "Example: servobench results resubmit j-000001-5f3a9c1e --server 127.0.0.1:7878 --json rerun.json");
  results->add_option("action", o->results_options.action, "list | show | compare | resubmit")
      ->required()
      ->check(CLI::IsMember({"list", "show", "compare", "resubmit"}));
  results->add_option("jobs", o->results_options.job_ids, "Job id(s): one for show and resubmit, two for compare");
  results->add_option("--server", o->results_options.server, "HOST:PORT of the servobench-server")->required();
  results->add_option("--limit", o->results_options.limit, "list: newest N jobs")->check(CLI::Range(1, 1000))->capture_default_str();
  results->add_option("--token-file", o->token_file, "File whose first line is the server's token");
  auto* results_detach = results->add_flag("--detach", o->results_options.detach,
                                           "resubmit: print the new job id and return; the job keeps running");
  auto* results_json = results->add_option("--json", o->results_options.json, "resubmit: write the metrics JSON to FILE");
  auto* results_quiet = results->add_flag("--quiet,-q", o->results_options.quiet, "resubmit: do not print the table");
  results->callback([=, &rc] {
    const std::string& action = o->results_options.action;
    if (action != "resubmit" && results_detach->count() + results_json->count() + results_quiet->count() > 0) {
      std::fprintf(stderr, "error: results %s: --detach, --json and --quiet are options of results resubmit\n",
                   action.c_str());
      rc = 2;
      return;
    }
    const std::size_t want = action == "show" || action == "resubmit" ? 1 : action == "compare" ? 2 : 0;
    if (o->results_options.job_ids.size() != want) {
      std::fprintf(stderr, "error: results %s: needs %zu job id(s), got %zu\n", o->results_options.action.c_str(), want,
                   o->results_options.job_ids.size());
      rc = 2;
      return;
    }
    Result<std::string> token = TokenFromFile(o->token_file);
    if (!token) {
      rc = BadInput(token.error());
      return;
    }
    o->results_options.token = std::move(token).value();
    rc = servobench::client::ResultsCommand(o->results_options);
  });
}

// `submit`, `status`, `cancel`, `result`, `results`: the service (server/PROTOCOL.md).
void AddServiceCommands(CLI::App& app, int& rc) {
  AddSubmitCommand(app, rc);
  AddJobCommand(app, rc, "status", "State and progress of a job on a server", servobench::client::StatusCommand);
  AddJobCommand(app, rc, "cancel", "Cancel a queued or running job on a server", servobench::client::CancelCommand);
  AddJobCommand(app, rc, "result", "The stored result of a job (works after reconnects and server restarts)",
                servobench::client::ResultCommand);
  AddResultsCommand(app, rc);
}

// `fly`: the scenario's remote vehicles driven from here (client/fly.h).
void AddFlyCommand(CLI::App& app, int& rc) {
  struct Options {
    servobench::client::FlyCommandOptions fly;
    std::string token_file;
    std::uint64_t seed = 0;
    int trials = 0;
    std::vector<std::filesystem::path> plugins;
  };
  const auto o = std::make_shared<Options>();
  auto* fly = app.add_subcommand(
      "fly",
      "Fly a scenario on a servobench-server with its remote vehicles driven by a controller running here.\n"
      "A vehicle is remote when the scenario gives it `controller: {type: remote, command: LEVEL}` (LEVEL: wrench,\n"
      "rotor_thrusts, attitude_thrust, velocity; the attitude_thrust and velocity levels are tracked by the\n"
      "server's inner loop, `inner_loop: mpc|pid`). The server simulates; at every control tick it sends each\n"
      "remote vehicle's observation (features, goal, state estimate) and waits for the commands (lockstep), so\n"
      "the flight does not depend on the network or on this computer's speed. --controller names the controller\n"
      "type (a built-in: ibvs_ltv_mpc, ibvs_mpc, ibvs_mpc_offset_free, ibvs_pid, or a plugin's with --plugin LIB.so); it is\n"
      "created per vehicle with --params and\n"
      "the vehicle's controller options of the scenario (ibvs, mpc, pid, limits), exactly as `servobench run`\n"
      "would create it, and its command level must be the scenario's `command`. The result is printed and\n"
      "written like `servobench submit` (a Monte Carlo job with --mc: every trial in turn).\n"
      "Numbers cross the wire exactly: ibvs_mpc flown remotely gives the metrics of ibvs_mpc in-process, but for\n"
      "the controller's own diagnostics (solver block, features_lost_steps) and `controller: remote`.\n"
      "Example (paper_sim with its vehicle's `type: ibvs_mpc` made `type: remote` + `command: wrench`):\n"
      "  sed 's/      type: ibvs_mpc/      type: remote\\n      command: wrench/' scenarios/paper_sim.yaml > remote.yaml\n"
      "  servobench-server & servobench fly remote.yaml --server 127.0.0.1:7878 --controller ibvs_mpc\n"
      "Protocol and faults: server/PROTOCOL.md (remote controllers), docs/service.md.\n"
      "Exit 0 the job finished (failed vehicles are results), 1 it did not, 2 bad input, 3 connection, 130 Ctrl-C.");
  fly->add_option("scenario", o->fly.scenario, "Scenario YAML file with remote vehicles")
      ->required()
      ->check(CLI::ExistingFile);
  fly->add_option("--server", o->fly.remote.server, "HOST:PORT of the servobench-server")->required();
  fly->add_option("--controller", o->fly.controller,
                  "Controller type that drives every remote vehicle (ibvs_ltv_mpc, ibvs_mpc, ibvs_mpc_offset_free, ibvs_pid, or a "
                  "plugin's type)")
      ->required();
  AddPluginOption(fly, o->plugins);
  fly->add_option("--params", o->fly.params_yaml,
                  "The type's params as a YAML map, e.g. '{gain: 0.5}' (what a scenario's controller.params holds)");
  fly->add_option("--token-file", o->token_file, "File whose first line is the server's token");
  fly->add_option("--json", o->fly.json, "Write the result metrics JSON to FILE");
  auto* seed_option = fly->add_option("--seed", o->seed, "Override the scenario's seed");
  fly->add_flag("--mc", o->fly.remote.montecarlo,
                "Fly the scenario's montecarlo section: every trial of every variant, one after another");
  auto* trials_option = fly->add_option("--trials", o->trials, "With --mc: number of trials")->check(CLI::Range(1, 10000000));
  fly->add_flag("--quiet,-q", o->fly.quiet, "Do not print the table or progress");
  fly->callback([=, &rc] {
    if (seed_option->count() > 0) o->fly.remote.seed = o->seed;
    if (trials_option->count() > 0) o->fly.remote.trials = o->trials;
    Result<std::string> token = TokenFromFile(o->token_file);
    if (!token) {
      rc = BadInput(token.error());
      return;
    }
    o->fly.remote.token = std::move(token).value();
    if (const servobench::Status loaded = servobench::client::LoadPlugins(o->plugins); !loaded) {
      std::fprintf(stderr, "error: %s\n", loaded.error().message.c_str());
      rc = 2;
      return;
    }
    rc = servobench::client::FlyCommand(o->fly);
  });
}

}  // namespace servobench::cli
#endif  // SERVOBENCH_HAVE_SERVER
