// `servobench fly` and FlyRemote against an in-process server: a built-in
// law flown remotely (ibvs_mpc on this side, the server in lockstep) gives
// the metrics of the same law in-process, bit for bit, for a run and for a
// Monte Carlo job; the fields that only the controller's own diagnostics
// feed are the documented exceptions (docs/service.md, "Remote controllers").
#include "servobench/client/fly.h"
#include "servobench/client/remote.h"

#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "servobench/server/engine/mc_runner.h"
#include "servobench/server/report/metrics_json.h"
#include "servobench/server/scenario/montecarlo.h"
#include "servobench/server/service/job.h"
#include "servobench/server/service/service.h"
#include "files.h"
#include "mission_yaml.h"
#include "running_service.h"
#include "test_paths.h"
#include "result_value.h"

namespace servobench::client {
namespace {

using nlohmann::json;
using servobench::testing::FreshDir;
using servobench::testing::ReadText;
using servobench::testing::RunningService;

constexpr const char* kRemote = "      type: remote\n      command: wrench";
constexpr const char* kLocal = "      type: ibvs_mpc";

std::string Replace(std::string text, const std::string& from, const std::string& to) {
  const auto at = text.find(from);
  EXPECT_NE(at, std::string::npos) << from;
  if (at != std::string::npos) text.replace(at, from.size(), to);
  return text;
}

std::string PaperSim() { return ReadText((servobench::testing::SourceDir() / "scenarios/paper_sim.yaml").string()); }

server::ServiceOptions Options(const std::filesystem::path& dir) {
  server::ServiceOptions o;
  o.port = 0;
  o.workers = 1;
  o.data_dir = dir;
  return o;
}

RemoteOptions At(const RunningService& server) {
  RemoteOptions r;
  r.server = "127.0.0.1:" + std::to_string(server.port());
  return r;
}

// A run's metrics without what measures the machine and without what only
// the controller's diagnostics feed: the solver block, and the controller's name.
json FlightMetrics(json metrics) {
  metrics = server::DeterministicMetrics(std::move(metrics));
  for (auto& v : metrics["vehicles"]) {
    v.erase("solver");
    v.erase("controller");
  }
  return metrics;
}

TEST(FlyRemote, IbvsMpcFlownRemotelyGivesTheInProcessMetricsOfPaperSim) {
  const std::string local_yaml = PaperSim();
  const std::string remote_yaml = Replace(local_yaml, kLocal, kRemote);
  server::ScenarioLoad local = server::ParseScenario(local_yaml);
  ASSERT_TRUE(local.scenario) << local.error;
  const json in_process = servobench::testing::ValueOrFail(server::RunToMetrics(*local.scenario, {}));

  RunningService server(Options(FreshDir("fly_paper_sim")));
  Result<ControllerFactory> factory = RegistryControllerFactory("ibvs_mpc", controllers::Params());
  ASSERT_TRUE(factory) << factory.error().message;
  const Result<std::string> remote = FlyRemote(At(server), remote_yaml, *factory);
  ASSERT_TRUE(remote) << remote.error().message;
  const json flown = json::parse(*remote);

  EXPECT_EQ(FlightMetrics(flown), FlightMetrics(in_process));
  // Every segment converged (the comparison is of a real flight), and the documented differences.
  for (const auto& s : flown["vehicles"][0]["segments"]) EXPECT_EQ(s["status"], "converged") << s.dump();
  EXPECT_EQ(flown["vehicles"][0]["controller"], "remote");
  EXPECT_EQ(in_process["vehicles"][0]["controller"], "ibvs_mpc");
  EXPECT_EQ(flown["vehicles"][0]["solver"]["count"], 0);
  EXPECT_EQ(in_process["vehicles"][0]["solver"]["count"], 8000);
  EXPECT_EQ(flown["sim_time_s"], 80.0);
}

// A Monte Carlo summary without the machine's numbers and the solver's diagnostics.
json FlightSummary(json summary) {
  summary.erase("wall_time_s");
  summary.erase("trials_per_second");
  for (auto& v : summary["per_variant"]) {
    for (const char* k : {"solve_p50_us", "solve_p99_us", "solve_max_us", "infeasible", "fallbacks", "worst"}) v.erase(k);
  }
  return summary;
}

TEST(FlyRemote, AMonteCarloJobFlownRemotelyGivesTheInProcessSummary) {
  // Each trial draws the truth's (and so the believed) mass: the client must
  // make every trial's controller from that trial's own scenario.
  const std::string mc =
      "montecarlo:\n  trials: 3\n  base_seed: 5\n  parameters:\n"
      "    - {path: \"vehicles[*].body.mass_kg\", distribution: uniform, relative: true, low: -0.1, high: 0.1}\n";
  const std::string local_yaml = servobench::testing::WithSegmentDuration(PaperSim(), 1.0) + mc;
  const std::string remote_yaml = Replace(local_yaml, kLocal, kRemote);
  server::MonteCarloLoad local = server::ParseMonteCarlo(local_yaml);
  ASSERT_TRUE(local.spec) << local.error;
  const json in_process =
      server::ToJson(server::RunMonteCarlo(*local.spec, local.base_yaml, "paper_sim", {}).summary);

  RunningService server(Options(FreshDir("fly_mc")));
  RemoteOptions options = At(server);
  options.montecarlo = true;
  int trials_seen = 0;
  Result<ControllerFactory> registry = RegistryControllerFactory("ibvs_mpc", controllers::Params());
  ASSERT_TRUE(registry) << registry.error().message;
  const ControllerFactory counting = [&](const FlyVehicle& v) {
    EXPECT_EQ(v.trial, trials_seen);
    EXPECT_EQ(v.variant, std::optional<int>(0));
    ++trials_seen;
    return (*registry)(v);
  };
  const Result<std::string> remote = FlyRemote(options, remote_yaml, counting);
  ASSERT_TRUE(remote) << remote.error().message;
  EXPECT_EQ(trials_seen, 3);
  const json flown = json::parse(*remote);
  EXPECT_EQ(FlightSummary(flown), FlightSummary(in_process));
  EXPECT_EQ(flown["per_variant"][0]["trials"], 3);
}

TEST(FlyRemote, TheCommandLevelMustBeTheTypesAndTheScenarioMustHaveARemoteVehicle) {
  server::ScenarioLoad velocity =
      server::ParseScenario(Replace(PaperSim(), kLocal, "      type: remote\n      command: velocity"));
  ASSERT_TRUE(velocity.scenario) << velocity.error;
  Status s = CheckRemoteVehicles(*velocity.scenario, "ibvs_mpc");
  ASSERT_FALSE(s);
  EXPECT_EQ(s.error().message,
            "vehicles[0].controller.command: velocity, but controller type ibvs_mpc commands wrench (set command: "
            "wrench in the scenario, or choose a type that commands velocity)");
  server::ScenarioLoad plain = server::ParseScenario(PaperSim());
  ASSERT_TRUE(plain.scenario);
  s = CheckRemoteVehicles(*plain.scenario, "ibvs_mpc");
  ASSERT_FALSE(s);
  EXPECT_EQ(s.error().message,
            "no vehicle has controller type remote, so there is nothing for --controller to fly (give a vehicle "
            "`controller: {type: remote, command: wrench}`, or fly it in-process with `servobench run`)");
  EXPECT_TRUE(CheckRemoteVehicles(*server::ParseScenario(Replace(PaperSim(), kLocal, kRemote)).scenario, "ibvs_pid"));

  Result<ControllerFactory> f = RegistryControllerFactory("ibvs_mcp", controllers::Params());
  ASSERT_FALSE(f);
  EXPECT_EQ(f.error().message,
            "--controller: unknown controller type 'ibvs_mcp'; registered: ibvs_ltv_mpc, ibvs_mpc, ibvs_mpc_offset_free, ibvs_pid");
  Result<controllers::Params> params = server::ParseControllerParams("{gain: 0.5}", "--params");
  ASSERT_TRUE(params) << params.error().message;
  f = RegistryControllerFactory("ibvs_mpc", *params);
  ASSERT_FALSE(f);
  EXPECT_EQ(f.error().message,
            "--params: the built-in type ibvs_mpc takes no params; its options are the controller's ibvs, reference, "
            "mpc, pid and offset_free sections");
  params = server::ParseControllerParams("[1, 2]", "--params");
  ASSERT_FALSE(params);
  EXPECT_EQ(params.error().message, "--params: expected a YAML map (key: value, ...), got a list");
}

TEST(FlyCommand, FliesTheScenarioFileAndWritesTheMetrics) {
  const auto dir = FreshDir("fly_command", /*create=*/true);
  RunningService server(Options(dir / "data"));
  const std::filesystem::path scenario = dir / "remote.yaml";
  std::ofstream(scenario) << Replace(servobench::testing::WithSegmentDuration(PaperSim(), 1.0), kLocal, kRemote);
  FlyCommandOptions options;
  options.scenario = scenario;
  options.remote = At(server);
  options.controller = "ibvs_mpc";
  options.json = dir / "out.json";
  options.quiet = true;
  EXPECT_EQ(FlyCommand(options), 0);
  std::ifstream in(options.json);
  const json metrics = json::parse(in);
  EXPECT_EQ(metrics["sim_time_s"], 4.0);
  EXPECT_EQ(metrics["vehicles"][0]["controller"], "remote");

  options.controller = "ibvs_mpc_offset_free";
  options.params_yaml = "[not a map]";
  ::testing::internal::CaptureStderr();
  EXPECT_EQ(FlyCommand(options), 2);
  EXPECT_EQ(::testing::internal::GetCapturedStderr(),
            "error: --params: expected a YAML map (key: value, ...), got a list\n");
}

TEST(FlyCommand, SubmitPointsARemoteScenarioToFly) {
  // `submit` answers no lockstep: it refuses before the job would time out.
  const auto dir = FreshDir("fly_submit", /*create=*/true);
  RunningService server(Options(dir / "data"));
  const std::filesystem::path scenario = dir / "remote.yaml";
  std::ofstream(scenario) << Replace(servobench::testing::WithSegmentDuration(PaperSim(), 1.0), kLocal, kRemote);
  SubmitCommandOptions options;
  options.scenario = scenario;
  options.server = "127.0.0.1:" + std::to_string(server.port());
  options.quiet = true;
  ::testing::internal::CaptureStderr();
  EXPECT_EQ(SubmitCommand(options), 2);
  EXPECT_EQ(::testing::internal::GetCapturedStderr(),
            "error: " + scenario.string() +
                ": vehicles[0].controller.type: remote; its controller runs in a client that answers the server every "
                "tick: fly it with `servobench fly SCENARIO --server HOST:PORT --controller TYPE`\n");
}

}  // namespace
}  // namespace servobench::client
