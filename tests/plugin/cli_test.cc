// Controller plugins through the executables: `servobench run --plugin`
// flies the example type ibvs_pd (examples/plugin_ibvs_pd) on the paper's
// scenario to `converged`; `servobench-server --plugin-dir` serves the same
// run to `servobench submit` with the same metrics; and every way a plugin
// or a scenario naming one can be wrong gets its exact message.
#include <sys/wait.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "files.h"
#include "server_process.h"
#include "servobench/server/service/job.h"
#include "test_paths.h"

namespace servobench {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;
using testing::FreshDir;
using testing::ReadText;
using testing::ServerProcess;

fs::path ExamplePlugin() { return testing::BuildDir() / "examples" / "plugin_ibvs_pd" / "libservobench_ibvs_pd.so"; }
fs::path TestPlugin(const std::string& name) {
  return testing::BuildDir() / "tests" / "plugin" / "plugins" / ("lib" + name + ".so");
}
fs::path ExampleScenario() { return testing::SourceDir() / "examples" / "plugin_ibvs_pd" / "paper_sim_ibvs_pd.yaml"; }

struct CliResult {
  int exit_code = -1;
  std::string out;
  std::string err;
};

std::string Quote(const std::string& s) { return "'" + s + "'"; }

// `servobench ARGS` (ARGS already quoted as needed), stdout and stderr captured.
CliResult Servobench(const std::string& args) {
  const fs::path err = FreshDir("cli_stderr");
  fs::create_directories(err);
  const std::string command = "timeout 300 " + Quote(testing::BuiltExecutable("client/servobench")) + " " + args +
                              " 2>" + Quote((err / "stderr.txt").string());
  CliResult result;
  FILE* pipe = ::popen(command.c_str(), "r");
  if (pipe == nullptr) return result;
  char buffer[4096];
  for (std::size_t n; (n = std::fread(buffer, 1, sizeof buffer, pipe)) > 0;) result.out.append(buffer, n);
  const int status = ::pclose(pipe);
  result.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  result.err = ReadText(err / "stderr.txt");
  return result;
}

std::string RunArgs(const fs::path& plugin, const fs::path& scenario) {
  return "run --plugin " + Quote(plugin.string()) + " " + Quote(scenario.string()) + " -q";
}

// The example scenario with one line replaced (`from` must occur in it).
fs::path ScenarioWith(const std::string& name, const std::string& from, const std::string& to) {
  std::string yaml = ReadText(ExampleScenario());
  const std::size_t at = yaml.find(from);
  EXPECT_NE(at, std::string::npos) << from;
  if (at != std::string::npos) yaml.replace(at, from.size(), to);
  const fs::path path = FreshDir("cli_scenarios", false) / (name + ".yaml");
  fs::create_directories(path.parent_path());
  std::ofstream(path) << yaml;
  return path;
}

json ReadJson(const fs::path& path) { return json::parse(ReadText(path)); }

TEST(PluginCli, RunFliesThePaperScenarioWithTheExamplePluginToConverged) {
  const fs::path out = FreshDir("cli_run", true) / "metrics.json";
  const CliResult r = Servobench("run --plugin " + Quote(ExamplePlugin().string()) + " " +
                                 Quote(ExampleScenario().string()) + " --json " + Quote(out.string()));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const json metrics = ReadJson(out);
  ASSERT_EQ(metrics["vehicles"].size(), 1u);
  const json& v = metrics["vehicles"][0];
  EXPECT_EQ(v["controller"], "ibvs_pd");
  EXPECT_EQ(v["status"], "converged") << v.dump(2);
  ASSERT_EQ(v["segments"].size(), 4u);
  for (const json& segment : v["segments"]) {
    EXPECT_EQ(segment["status"], "converged") << segment.dump(2);
    EXPECT_LT(segment["steady_state_px"].get<double>(), 0.5) << segment["name"];
  }
  EXPECT_NE(r.out.find("uav0     ibvs_pd"), std::string::npos) << r.out;
}

TEST(PluginCli, ServerWithPluginDirGivesTheSameMetricsAsTheLocalRun) {
  const fs::path dir = FreshDir("cli_server", true);
  const fs::path plugins = dir / "plugins";
  fs::create_directories(plugins);
  fs::create_symlink(ExamplePlugin(), plugins / "libservobench_ibvs_pd.so");
  ServerProcess server({"--plugin-dir", plugins.string(), "--data-dir", (dir / "data").string(), "--workers", "1"});
  ASSERT_TRUE(server.started()) << server.stderr_text();
  ASSERT_EQ(server.startup_lines().size(), 1u);
  EXPECT_EQ(server.startup_lines()[0], "servobench-server: plugin " + (plugins / "libservobench_ibvs_pd.so").string() +
                                           ": controller types ibvs_pd");

  const CliResult local = Servobench(RunArgs(ExamplePlugin(), ExampleScenario()) + " --json " + Quote((dir / "local.json").string()));
  ASSERT_EQ(local.exit_code, 0) << local.err;
  // `submit` checks the scenario here first: the client needs the plugin too.
  const CliResult remote = Servobench("submit --plugin " + Quote(ExamplePlugin().string()) + " " +
                                      Quote(ExampleScenario().string()) + " --server " + server.address() +
                                      " -q --json " + Quote((dir / "remote.json").string()));
  ASSERT_EQ(remote.exit_code, 0) << remote.err;
  const json local_metrics = ReadJson(dir / "local.json");
  const json remote_metrics = ReadJson(dir / "remote.json");
  EXPECT_EQ(local_metrics["vehicles"][0]["status"], "converged");
  EXPECT_EQ(server::DeterministicMetrics(remote_metrics), server::DeterministicMetrics(local_metrics));
}

TEST(PluginCli, ServerWithoutThePluginRejectsTheType) {
  const fs::path dir = FreshDir("cli_server_plain", true);
  ServerProcess server({"--data-dir", (dir / "data").string(), "--workers", "1"});
  ASSERT_TRUE(server.started()) << server.stderr_text();
  EXPECT_TRUE(server.startup_lines().empty());
  const CliResult r = Servobench("submit --plugin " + Quote(ExamplePlugin().string()) + " " +
                                 Quote(ExampleScenario().string()) + " --server " + server.address() + " -q");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("vehicles[0].controller.type: unknown controller type 'ibvs_pd'; registered: ibvs_ltv_mpc, ibvs_mpc, "
                       "ibvs_mpc_offset_free, ibvs_pid, remote (a plugin's types need --plugin LIB.so, or --plugin-dir "
                       "on the server)"),
            std::string::npos)
      << r.err;
}

TEST(PluginCli, ServerRefusesToStartWithABadPluginDir) {
  const fs::path dir = FreshDir("cli_server_bad", true);
  const fs::path plugins = dir / "plugins";
  fs::create_directories(plugins);
  fs::copy_file(ExamplePlugin(), plugins / "a_ibvs_pd.so");
  fs::copy_file(TestPlugin("test_plugin_abi_999"), plugins / "b_abi_999.so");
  {
    ServerProcess server({"--plugin-dir", plugins.string(), "--data-dir", (dir / "data").string()});
    EXPECT_FALSE(server.started());
    EXPECT_EQ(server.exit_code(), 2);
    EXPECT_EQ(server.stderr_text(), "error: --plugin-dir: " + (plugins / "b_abi_999.so").string() +
                                        ": plugin ABI version 999, this servobench speaks 3; rebuild the plugin "
                                        "against this servobench's headers\n");
  }
  ServerProcess missing({"--plugin-dir", (dir / "nowhere").string(), "--data-dir", (dir / "data").string()});
  EXPECT_FALSE(missing.started());
  EXPECT_EQ(missing.exit_code(), 2);
  EXPECT_EQ(missing.stderr_text(), "error: --plugin-dir: " + (dir / "nowhere").string() + ": no such directory\n");
}

TEST(PluginCli, ServerHelpTeachesThePluginDir) {
  const fs::path dir = FreshDir("cli_server_help", true);
  const std::string command = Quote(testing::BuiltExecutable("server/apps/servobench-server")) + " --help > " +
                              Quote((dir / "help.txt").string());
  ASSERT_EQ(std::system(command.c_str()), 0);
  const std::string help = ReadText(dir / "help.txt");
  EXPECT_NE(help.find("--plugin-dir"), std::string::npos) << help;
  EXPECT_NE(help.find("docs/controllers.md"), std::string::npos) << help;
}

TEST(PluginCli, ControllersListsTheTypesWithTheirLevel) {
  const CliResult plain = Servobench("controllers");
  ASSERT_EQ(plain.exit_code, 0) << plain.err;
  EXPECT_EQ(plain.out.find("ibvs_pd"), std::string::npos) << plain.out;
  EXPECT_NE(plain.out.find("\nibvs_mpc              wrench           the paper's IBVS-MPC"), std::string::npos)
      << plain.out;
  const CliResult with = Servobench("controllers --plugin " + Quote(ExamplePlugin().string()) + " --plugin " +
                                    Quote(TestPlugin("test_plugin_hover").string()));
  ASSERT_EQ(with.exit_code, 0) << with.err;
  EXPECT_NE(with.out.find("\nibvs_pd               wrench           example plugin: IBVS velocity law"),
            std::string::npos)
      << with.out;
  EXPECT_NE(with.out.find("\ntest_hover            velocity         test plugin: holds still"), std::string::npos)
      << with.out;
  EXPECT_NE(with.out.find("\nremote                (the scenario's)"), std::string::npos) << with.out;
  const CliResult help = Servobench("run --help");
  EXPECT_NE(help.out.find("--plugin LIB.so"), std::string::npos) << help.out;
  EXPECT_NE(help.out.find("servobench controllers"), std::string::npos) << help.out;
}

// ------------------------------------------------------------ errors

void ExpectStderr(const CliResult& r, const std::string& line) {
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_EQ(r.err, line + "\n");
}

TEST(PluginCli, UnknownTypeWithoutThePlugin) {
  const CliResult r = Servobench("run " + Quote(ExampleScenario().string()) + " -q");
  ExpectStderr(r, "error: " + ExampleScenario().string() +
                      ": vehicles[0].controller.type: unknown controller type 'ibvs_pd'; registered: ibvs_ltv_mpc, ibvs_mpc, "
                      "ibvs_mpc_offset_free, ibvs_pid, remote (a plugin's types need --plugin LIB.so, or --plugin-dir "
                      "on the server)");
}

TEST(PluginCli, BadParamsNameTheField) {
  const fs::path bad = ScenarioWith("bad_gain", "gain: 0.5 ", "gain: -1 ");
  ExpectStderr(Servobench(RunArgs(ExamplePlugin(), bad)),
               "error: " + bad.string() + ": vehicles[0].controller.params.gain: must be > 0, got -1");
  const fs::path list = ScenarioWith("bad_kp", "kp_att: [100, 100, 16]", "kp_att: [100, 16]");
  ExpectStderr(Servobench(RunArgs(ExamplePlugin(), list)),
               "error: " + list.string() + ": vehicles[0].controller.params.kp_att: expected a list of 3 numbers, got 2 elements");
  const fs::path key = ScenarioWith("bad_key", "max_speed_mps: 1", "max_speed: 1");
  ExpectStderr(Servobench(RunArgs(ExamplePlugin(), key)),
               "error: " + key.string() +
                   ": vehicles[0].controller.params.max_speed: unknown key; accepted: gain, kv, kp_att, kd_att, "
                   "max_tilt_deg, max_speed_mps");
}

TEST(PluginCli, PluginThatIsNoSharedLibrary) {
  const fs::path text = FreshDir("cli_text", true) / "README.so";
  std::ofstream(text) << "This text file is named like a plugin; it is long enough to be read as an ELF header.\n";
  ExpectStderr(Servobench(RunArgs(text, ExampleScenario())),
               "error: --plugin: " + text.string() + ": cannot load as a shared library: " + text.string() +
                   ": invalid ELF header");
  const fs::path missing = FreshDir("cli_missing") / "libnothing.so";
  ExpectStderr(Servobench(RunArgs(missing, ExampleScenario())), "error: --plugin: " + missing.string() + ": no such file");
}

TEST(PluginCli, PluginWithoutTheEntryPoints) {
  const fs::path lib = TestPlugin("test_not_a_plugin");
  ExpectStderr(Servobench(RunArgs(lib, ExampleScenario())),
               "error: --plugin: " + lib.string() +
                   ": not a servobench plugin: no symbol servobench_plugin_abi_version (a plugin defines its entry "
                   "points with SERVOBENCH_PLUGIN(fn), servobench/controllers/plugin.h)");
}

TEST(PluginCli, PluginOfAnotherAbiVersion) {
  const fs::path lib = TestPlugin("test_plugin_abi_999");
  ExpectStderr(Servobench(RunArgs(lib, ExampleScenario())),
               "error: --plugin: " + lib.string() +
                   ": plugin ABI version 999, this servobench speaks 3; rebuild the plugin against this servobench's "
                   "headers");
}

TEST(PluginCli, DuplicateTypeNames) {
  const fs::path copy = FreshDir("cli_copy", true) / "libcopy.so";
  fs::copy_file(ExamplePlugin(), copy);
  ExpectStderr(Servobench("run --plugin " + Quote(ExamplePlugin().string()) + " --plugin " + Quote(copy.string()) + " " +
                          Quote(ExampleScenario().string()) + " -q"),
               "error: --plugin: " + copy.string() +
                   ": registering its controller types: controller type ibvs_pd is already registered");
  const fs::path builtin = TestPlugin("test_plugin_named_ibvs_mpc");
  ExpectStderr(Servobench(RunArgs(builtin, ExampleScenario())),
               "error: --plugin: " + builtin.string() +
                   ": registering its controller types: controller type ibvs_mpc is already registered");
  const fs::path remote = TestPlugin("test_plugin_named_remote");
  ExpectStderr(Servobench(RunArgs(remote, ExampleScenario())),
               "error: --plugin: " + remote.string() +
                   ": registering its controller types: controller type name 'remote' is reserved for controllers "
                   "driven over the protocol");
  // The same file twice is one plugin, loaded once.
  const CliResult twice = Servobench("run --plugin " + Quote(ExamplePlugin().string()) + " --plugin " +
                                     Quote(ExamplePlugin().string()) + " " + Quote(ExampleScenario().string()) + " -q");
  EXPECT_EQ(twice.exit_code, 0) << twice.err;
}

TEST(PluginCli, McLoadsPluginsToo) {
  const fs::path dir = FreshDir("cli_mc", true);
  std::string yaml = ReadText(ExampleScenario());
  // Two short trials with a mass error: enough to see the plugin fly through `mc`.
  const std::size_t mission = yaml.find("mission:\n");
  ASSERT_NE(mission, std::string::npos);
  yaml = yaml.substr(0, mission) +
         "mission:\n  - {name: hold, duration_s: 2, goal: {distance_m: 1.3, left_m: 0, up_m: 0, yaw_deg: 0}}\n" +
         yaml.substr(yaml.find("\nvehicles:") + 1) +
         "montecarlo:\n  trials: 2\n  base_seed: 5\n  parameters:\n    - {path: \"vehicles[*].body.mass_kg\", "
         "distribution: uniform, relative: true, low: -0.03, high: 0.03}\n";
  std::ofstream(dir / "mc.yaml") << yaml;
  const CliResult r = Servobench("mc --plugin " + Quote(ExamplePlugin().string()) + " " +
                                 Quote((dir / "mc.yaml").string()) + " -q --json " + Quote((dir / "mc.json").string()));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const json summary = ReadJson(dir / "mc.json");
  ASSERT_FALSE(summary["per_variant"].empty()) << summary.dump(2);
  EXPECT_EQ(summary["per_variant"][0]["trials"], 2) << summary.dump(2);
  const CliResult without = Servobench("mc " + Quote((dir / "mc.yaml").string()) + " -q");
  EXPECT_EQ(without.exit_code, 2);
  EXPECT_NE(without.err.find("unknown controller type 'ibvs_pd'"), std::string::npos) << without.err;
}

}  // namespace
}  // namespace servobench
