// The subcommands of the servobench CLI (main.cc). Each Add* registers one
// command or a family of them with its options and --help text, and a
// callback that runs it and sets `rc` (0 done, 1 failed, 2 bad input; see
// docs/cli.md).
#pragma once

#include <filesystem>
#include <vector>

#include <CLI/CLI.hpp>

namespace servobench::cli {

// cli_bench.cc: `bench mpc` (returns the `bench` command, for `bench run`).
CLI::App* AddBenchMpcCommand(CLI::App& app, int& rc);
// cli_logs.cc: `identify`, `log info|messages|export|params`.
void AddIdentifyCommand(CLI::App& app, int& rc);
void AddLogCommands(CLI::App& app, int& rc);

#ifdef SERVOBENCH_HAVE_SERVER
// cli_bench.cc: `bench run`.
void AddBenchRunCommand(CLI::App* bench, int& rc);
// cli_scenario.cc: `run`, `mc`, `controllers`, `schema`, and the --plugin
// option they (and the service commands) share.
void AddPluginOption(CLI::App* command, std::vector<std::filesystem::path>& plugins);
void AddRunCommand(CLI::App& app, int& rc);
void AddMcCommand(CLI::App& app, int& rc);
void AddControllersCommand(CLI::App& app, int& rc);
void AddSchemaCommand(CLI::App& app, int& rc);
// cli_service.cc: `suite`, `submit`, `status`, `cancel`, `result`, `results`, `fly`.
void AddSuiteCommand(CLI::App& app, int& rc);
void AddServiceCommands(CLI::App& app, int& rc);
void AddFlyCommand(CLI::App& app, int& rc);
#endif

}  // namespace servobench::cli
