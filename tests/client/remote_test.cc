// The CLI's remote commands against an in-process server: `submit` writes
// the same metrics as `run` (every field that does not measure the
// machine), and addresses are checked with clear messages.
#include "servobench/client/remote.h"

#include <signal.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <string>
#include <thread>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "servobench/client/run_command.h"
#include "servobench/server/service/job.h"
#include "servobench/server/service/result_store.h"
#include "servobench/server/service/service.h"
#include "files.h"
#include "running_service.h"
#include "test_paths.h"

namespace servobench::client {
namespace {

using nlohmann::json;
using servobench::testing::FreshDir;
using servobench::testing::RunningService;

json ReadJson(const std::filesystem::path& p) {
  std::ifstream in(p);
  return json::parse(in);
}

std::string Replace(std::string text, const std::string& from, const std::string& to) {
  text.replace(text.find(from), from.size(), to);
  return text;
}

TEST(RemoteTest, ServerAddressParsing) {
  Result<ServerAddress> a = ParseServerAddress("127.0.0.1:9000");
  ASSERT_TRUE(a) << a.error().message;
  EXPECT_EQ(a->host, "127.0.0.1");
  EXPECT_EQ(a->port, 9000);
  a = ParseServerAddress("lab-box");
  ASSERT_TRUE(a) << a.error().message;
  EXPECT_EQ(a->host, "lab-box");
  EXPECT_EQ(a->port, 7878);
  a = ParseServerAddress("host:0");
  ASSERT_FALSE(a);
  EXPECT_EQ(a.error().message, "--server host:0: port must be in [1, 65535], got '0'");
  EXPECT_FALSE(ParseServerAddress("host:http"));
  a = ParseServerAddress(":7878");
  ASSERT_FALSE(a);
  EXPECT_EQ(a.error().message, "--server :7878: expected HOST:PORT");
}

TEST(RemoteTest, SubmitWritesTheSameMetricsAsRun) {
  const auto dir = FreshDir("remote", /*create=*/true);
  server::ServiceOptions options;
  options.port = 0;
  options.workers = 1;
  options.data_dir = dir / "data";
  RunningService service(options);
  ASSERT_TRUE(service.started());

  const std::string scenario = (servobench::testing::SourceDir() / "scenarios/kinematic.yaml").string();
  SubmitCommandOptions submit;
  submit.scenario = scenario;
  submit.server = "127.0.0.1:" + std::to_string(service.port());
  submit.json = dir / "remote.json";
  submit.quiet = true;
  EXPECT_EQ(SubmitCommand(submit), 0);

  RunCommandOptions run;
  run.scenario = scenario;
  run.json = dir / "local.json";
  run.quiet = true;
  EXPECT_EQ(RunScenarioCommand(run), 0);
  EXPECT_EQ(server::DeterministicMetrics(ReadJson(submit.json)), server::DeterministicMetrics(ReadJson(run.json)));

  // A scenario that names a model file (as `servobench identify -o` writes
  // it) flies on the server as it does here: submit reads the file and sends
  // it inline, since the server opens no file a client names.
  std::filesystem::create_directories(dir / "models");
  std::ofstream(dir / "models/believed.yaml") << "mass_kg: 1.6\nrotors: {thrust_scale: 0.98}\n";
  const std::string with_model =
      "name: with_model_file\nseed: 4\ntargets:\n  - {name: tag0, side_m: 0.3, position_m: [1.3, 0, 1.5]}\n"
      "vehicles:\n  - name: v0\n    body: {mass_kg: 1.5}\n    controller: {model: models/believed.yaml}\n"
      "    mission:\n      - {duration_s: 2, goal: {distance_m: 1.3}}\n";
  std::ofstream(dir / "with_model.yaml") << with_model;
  submit.scenario = dir / "with_model.yaml";
  submit.json = dir / "remote_model.json";
  EXPECT_EQ(SubmitCommand(submit), 0);
  run.scenario = submit.scenario;
  run.json = dir / "local_model.json";
  EXPECT_EQ(RunScenarioCommand(run), 0);
  const json remote_model = server::DeterministicMetrics(ReadJson(submit.json));
  EXPECT_EQ(remote_model, server::DeterministicMetrics(ReadJson(run.json)));
  // ... and the belief made a difference: without it the flight is another.
  std::ofstream(dir / "no_model.yaml") << Replace(with_model, "    controller: {model: models/believed.yaml}\n", "");
  run.scenario = dir / "no_model.yaml";
  run.json = dir / "local_no_model.json";
  EXPECT_EQ(RunScenarioCommand(run), 0);
  EXPECT_NE(remote_model["vehicles"], server::DeterministicMetrics(ReadJson(run.json))["vehicles"]);
  // A model file that is missing is the client's error (exit 2, nothing sent).
  std::ofstream(dir / "missing_model.yaml") << Replace(with_model, "models/believed.yaml", "models/none.yaml");
  submit.scenario = dir / "missing_model.yaml";
  EXPECT_EQ(SubmitCommand(submit), 2);

  // A scenario the server rejects: exit code 2 (bad input).
  std::ofstream(dir / "bad.yaml") << "name: bad\nvehicles: []\n";
  submit.scenario = dir / "bad.yaml";
  EXPECT_EQ(SubmitCommand(submit), 2);
  // Nobody listening: exit code 3.
  service.Stop();
  submit.scenario = scenario;
  EXPECT_EQ(SubmitCommand(submit), 3);
  std::filesystem::remove_all(dir);
}

// Ctrl-C while `submit` follows a job cancels the job on the server and
// exits 130 (the shell's status for SIGINT) instead of ending the client.
TEST(RemoteTest, CtrlCWhileFollowingCancelsTheJob) {
  const auto dir = FreshDir("remote_sigint", /*create=*/true);
  std::atomic<bool> job_started{false};
  server::ServiceOptions options;
  options.port = 0;
  options.workers = 1;
  options.data_dir = dir / "data";
  options.before_job = [&job_started](const std::string&) { job_started = true; };
  RunningService service(options);
  ASSERT_TRUE(service.started());

  // A SIGINT that came before the client's own handler is in place would
  // end the test process: the test's handler catches it meanwhile.
  struct sigaction test_handler {};
  test_handler.sa_handler = +[](int) {};
  sigemptyset(&test_handler.sa_mask);
  struct sigaction previous {};
  sigaction(SIGINT, &test_handler, &previous);
  std::atomic<bool> submit_returned{false};
  std::atomic<bool> sent{false};
  std::thread interrupter([&] {
    while (!submit_returned) {
      struct sigaction now {};
      sigaction(SIGINT, nullptr, &now);
      if (job_started && now.sa_handler != test_handler.sa_handler) {
        sent = true;
        kill(getpid(), SIGINT);
        return;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
  });
  SubmitCommandOptions submit;
  submit.scenario = servobench::testing::SourceDir() / "scenarios/mc_robustness.yaml";
  submit.server = "127.0.0.1:" + std::to_string(service.port());
  submit.montecarlo = true;
  submit.trials = 40;  // 240 flights: far longer than the cancel takes to arrive
  submit.quiet = true;
  const int rc = SubmitCommand(submit);
  submit_returned = true;
  interrupter.join();
  struct sigaction restored {};
  sigaction(SIGINT, &previous, &restored);
  EXPECT_TRUE(sent);
  EXPECT_EQ(rc, 130);
  // The client put the test's handler back when it stopped following.
  EXPECT_EQ(restored.sa_handler, test_handler.sa_handler);

  ResultsCommandOptions results;
  results.server = submit.server;
  results.action = "list";
  ::testing::internal::CaptureStdout();
  ASSERT_EQ(ResultsCommand(results), 0);
  const std::string listing = ::testing::internal::GetCapturedStdout();
  EXPECT_NE(listing.find(" cancelled "), std::string::npos) << listing;
  std::filesystem::remove_all(dir);
}

// A stored Monte Carlo job reads back as its summary lines (one per
// variant) through `result`, `results show` and `results compare`.
TEST(RemoteTest, MonteCarloResultsShowTheirSummary) {
  const auto dir = FreshDir("remote_mc", /*create=*/true);
  server::ServiceOptions options;
  options.port = 0;
  options.workers = 2;
  options.data_dir = dir / "data";
  RunningService service(options);
  ASSERT_TRUE(service.started());
  const std::string address = "127.0.0.1:" + std::to_string(service.port());
  SubmitCommandOptions submit;
  submit.scenario = servobench::testing::SourceDir() / "scenarios/mc_robustness.yaml";
  submit.server = address;
  submit.montecarlo = true;
  submit.trials = 1;
  submit.json = dir / "mc.json";
  submit.quiet = true;
  ASSERT_EQ(SubmitCommand(submit), 0);
  ASSERT_EQ(SubmitCommand(submit), 0);
  const json summary = ReadJson(submit.json);
  const auto variants = static_cast<std::ptrdiff_t>(summary["per_variant"].size());
  ASSERT_GE(variants, 2);  // mc_robustness has several

  ResultsCommandOptions results;
  results.server = address;
  results.action = "list";
  ::testing::internal::CaptureStdout();
  ASSERT_EQ(ResultsCommand(results), 0);
  const std::string listing = ::testing::internal::GetCapturedStdout();
  std::vector<std::string> ids;
  for (std::size_t at = listing.find("j-"); at != std::string::npos; at = listing.find("j-", at + 1)) {
    ids.push_back(listing.substr(at, listing.find(' ', at) - at));
  }
  ASSERT_EQ(ids.size(), 2u) << listing;

  std::string expected;
  for (const auto& v : summary["per_variant"]) {
    expected += v["name"].get<std::string>() + " ";
    expected.resize(std::max<std::size_t>(expected.size(), 17), ' ');
    expected += "success " + std::to_string(v["successes"].get<int>()) + " / 1";
    break;  // the first variant's line is enough to check the layout
  }
  JobCommandOptions result;
  result.server = address;
  result.job_id = ids[0];
  ::testing::internal::CaptureStdout();
  EXPECT_EQ(ResultCommand(result), 0);
  const std::string shown = ::testing::internal::GetCapturedStdout();
  EXPECT_EQ(shown.rfind(expected, 0), 0u) << shown;
  EXPECT_EQ(std::count(shown.begin(), shown.end(), '\n'), variants) << shown;  // one line per variant

  results.action = "show";
  results.job_ids = {ids[0]};
  ::testing::internal::CaptureStdout();
  EXPECT_EQ(ResultsCommand(results), 0);
  EXPECT_EQ(::testing::internal::GetCapturedStdout(), shown);
  results.action = "compare";
  results.job_ids = {ids[0], ids[1]};
  ::testing::internal::CaptureStdout();
  EXPECT_EQ(ResultsCommand(results), 0);
  EXPECT_EQ(::testing::internal::GetCapturedStdout(), "A (" + ids[0] + "):\n" + shown + "B (" + ids[1] + "):\n" + shown);

  // A resubmitted Monte Carlo job runs the stored trial count (1, not the
  // scenario's) and prints the same summary.
  results.action = "resubmit";
  results.job_ids = {ids[0]};
  ::testing::internal::CaptureStdout();
  EXPECT_EQ(ResultsCommand(results), 0);
  EXPECT_EQ(::testing::internal::GetCapturedStdout(), shown);
  std::filesystem::remove_all(dir);
}

// `results resubmit JOB` re-runs a stored job with its stored scenario text
// and seed: the new job's metrics equal the original's bit for bit (all but
// the fields that measure the machine), and an unknown id is a server error
// (exit 2) that names the field.
TEST(RemoteTest, ResultsResubmitGivesTheOriginalsMetricsBitForBit) {
  const auto dir = FreshDir("remote_resubmit", /*create=*/true);
  server::ServiceOptions options;
  options.port = 0;
  options.workers = 1;
  options.data_dir = dir / "data";
  RunningService service(options);
  ASSERT_TRUE(service.started());
  const std::string address = "127.0.0.1:" + std::to_string(service.port());
  SubmitCommandOptions submit;
  submit.scenario = servobench::testing::SourceDir() / "scenarios/kinematic.yaml";
  submit.server = address;
  submit.seed = 11;
  submit.json = dir / "first.json";
  submit.quiet = true;
  ASSERT_EQ(SubmitCommand(submit), 0);
  const auto listed = service.service().store().List(1);
  ASSERT_EQ(listed.size(), 1u);
  const std::string original = listed[0].job_id;

  ResultsCommandOptions results;
  results.server = address;
  results.action = "resubmit";
  results.job_ids = {original};
  results.json = dir / "again.json";
  results.quiet = true;
  ::testing::internal::CaptureStderr();
  EXPECT_EQ(ResultsCommand(results), 0);
  const std::string said = ::testing::internal::GetCapturedStderr();
  EXPECT_NE(said.find(" accepted by " + address), std::string::npos) << said;
  EXPECT_EQ(said.find(original), std::string::npos) << "a new job, not the original: " << said;
  const json first = ReadJson(submit.json);
  const json again = ReadJson(results.json);
  EXPECT_EQ(again["seed"], 11);
  EXPECT_EQ(server::DeterministicMetrics(again), server::DeterministicMetrics(first));
  EXPECT_EQ(service.service().store().List(10).size(), 2u);

  results.job_ids = {"j-999999-00000000"};
  ::testing::internal::CaptureStderr();
  EXPECT_EQ(ResultsCommand(results), 2);
  EXPECT_EQ(::testing::internal::GetCapturedStderr(),
            "error: resubmit.job_id: no job 'j-999999-00000000' (unknown_job)\n");
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace servobench::client
