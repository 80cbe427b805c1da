// `servobench suite --server` against a loopback Service: every (scenario,
// controller) becomes a stored job (listed by `servobench results list`,
// comparable with `results compare`), the numbers are those of the
// in-process suite, a server whose per-connection queue is shorter than the
// client's window still gets every job, and refusals / no server are exit codes.
#include <algorithm>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>
#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "servobench/client/remote.h"
#include "servobench/client/suite_command.h"
#include "servobench/server/service/service.h"
#include "files.h"
#include "running_service.h"
#include "test_paths.h"

namespace servobench::client {
namespace {

using nlohmann::json;
using servobench::testing::FreshDir;
using servobench::testing::RunningService;
using servobench::testing::SourceDir;

json ReadJson(const std::filesystem::path& p) {
  std::ifstream in(p);
  return json::parse(in);
}

// The JSON without what measures the machine (solve times) or names the place (server, job ids).
json Deterministic(json suite) {
  suite.erase("server");
  for (json& c : suite["controllers"]) {
    for (json& s : c["scenarios"]) {
      s.erase("job_id");
      s.erase("solve_p99_us");
      s["cells"].erase("solve_p99_us");
    }
  }
  return suite;
}

server::ServiceOptions Options(const std::filesystem::path& dir) {
  server::ServiceOptions options;
  options.port = 0;
  options.workers = 2;
  options.data_dir = dir / "data";
  return options;
}

int Suite(SuiteCommandOptions options, std::string* out, std::string* err) {
  ::testing::internal::CaptureStdout();
  ::testing::internal::CaptureStderr();
  const int rc = SuiteCommand(options);
  *out = ::testing::internal::GetCapturedStdout();
  *err = ::testing::internal::GetCapturedStderr();
  return rc;
}

TEST(SuiteRemoteCliTest, EveryJobIsStoredOnTheServer) {
  const auto dir = FreshDir("suite_remote", /*create=*/true);
  server::ServiceOptions service_options = Options(dir);
  service_options.max_queued_per_connection = 2;  // below the client's window of 8: it must adapt
  RunningService service(service_options);
  ASSERT_TRUE(service.started());
  const std::string address = "127.0.0.1:" + std::to_string(service.port());

  SuiteCommandOptions options;
  options.suite = SourceDir() / "tests/data/suite/suite.yaml";
  options.server = address;
  options.json = dir / "remote.json";
  std::string table, err;
  ASSERT_EQ(Suite(options, &table, &err), 0) << err;
  const json remote = ReadJson(options.json);
  EXPECT_EQ(remote["server"], address);

  // One job per row: 2 controllers x (run, Monte Carlo) + the kinematic scenario once.
  std::vector<std::string> ids;
  for (const json& c : remote["controllers"]) {
    for (const json& s : c["scenarios"]) {
      ASSERT_TRUE(s["job_id"].is_string()) << s.dump();
      const std::string id = s["job_id"];
      ids.push_back(id);
      EXPECT_NE(err.find("job " + id + " accepted: " + s["scenario"].get<std::string>() + " / " +
                         c["controller"].get<std::string>() + "\n"),
                std::string::npos)
          << err;
      // The table's last column is the job id.
      bool found = false;
      std::istringstream lines(table);
      const std::string scenario = s["scenario"].get<std::string>() + ' ';
      std::string controller = " ";  // in steps: GCC 12 warns falsely (-Wrestrict) on "literal" + std::string
      controller += c["controller"].get<std::string>();
      controller += ' ';
      for (std::string line; std::getline(lines, line);) {
        if (line.rfind(scenario, 0) == 0 && line.find(controller) != std::string::npos)
          found = line.size() > id.size() && line.substr(line.size() - id.size()) == id;
      }
      EXPECT_TRUE(found) << id << "\n" << table;
    }
  }
  ASSERT_EQ(ids.size(), 5u);
  EXPECT_EQ(std::set<std::string>(ids.begin(), ids.end()).size(), 5u);

  // The same numbers as in-process.
  SuiteCommandOptions local = options;
  local.server.clear();
  local.json = dir / "local.json";
  local.quiet = true;
  std::string local_table;
  ASSERT_EQ(Suite(local, &local_table, &err), 0) << err;
  EXPECT_EQ(Deterministic(remote), Deterministic(ReadJson(local.json)));

  // Stored: `servobench results list` shows every job, finished.
  ResultsCommandOptions results;
  results.server = address;
  results.action = "list";
  ::testing::internal::CaptureStdout();
  EXPECT_EQ(ResultsCommand(results), 0);
  const std::string list = ::testing::internal::GetCapturedStdout();
  for (const std::string& id : ids) {
    const std::size_t at = list.find(id);
    ASSERT_NE(at, std::string::npos) << id << "\n" << list;
    EXPECT_NE(list.substr(at, list.find('\n', at) - at).find(" finished "), std::string::npos) << list;
  }
  // ... and the two controllers' runs of short_run compare.
  results.action = "compare";
  results.job_ids = {remote["controllers"][0]["scenarios"][0]["job_id"], remote["controllers"][1]["scenarios"][0]["job_id"]};
  ::testing::internal::CaptureStdout();
  EXPECT_EQ(ResultsCommand(results), 0);
  const std::string compare = ::testing::internal::GetCapturedStdout();
  EXPECT_EQ(compare.rfind("compare " + results.job_ids[0] + " (A, short_run) with " + results.job_ids[1] +
                              " (B, short_run)\n", 0),
            0u)
      << compare;

  // Nobody listening: exit 3, no table.
  service.Stop();
  options.json.clear();
  EXPECT_EQ(Suite(options, &table, &err), 3);
  EXPECT_EQ(table, "");
  EXPECT_EQ(err.rfind("error: --server " + address + ": cannot connect", 0), 0u) << err;
  std::filesystem::remove_all(dir);
}

TEST(SuiteRemoteCliTest, AJobTheServerRefusesIsBadInput) {
  const auto dir = FreshDir("suite_refused", /*create=*/true);
  server::ServiceOptions service_options = Options(dir);
  service_options.limits.max_trials = 2;  // the suite asks for 3
  RunningService service(service_options);
  ASSERT_TRUE(service.started());
  SuiteCommandOptions options;
  options.suite = SourceDir() / "tests/data/suite/suite.yaml";
  options.server = "127.0.0.1:" + std::to_string(service.port());
  options.controllers = {"ibvs_pid"};
  options.quiet = true;
  options.json = dir / "refused.json";
  std::string table, err;
  EXPECT_EQ(Suite(options, &table, &err), 2);
  EXPECT_EQ(err,
            "error: controller ibvs_pid, scenario " + (SourceDir() / "tests/data/suite/short_mc.yaml").string() +
                ": the server refused it: montecarlo.trials: 3, the limit is 2 (--max-trials) (limit_exceeded)\n");
  // The others ran; the refused one is in the table and the JSON with its reason.
  const json suite = ReadJson(options.json);
  const json& mc = suite["controllers"][0]["scenarios"][1];
  EXPECT_EQ(mc["scenario"], "mc");
  EXPECT_TRUE(mc["job_id"].is_null());
  EXPECT_EQ(mc["error"], "refused: montecarlo.trials: 3, the limit is 2 (--max-trials) (limit_exceeded)");
  EXPECT_NE(table.find("(refused: montecarlo.trials: 3, the limit is 2 (--max-trials) (limit_exceeded))  -\n"),
            std::string::npos)
      << table;
  EXPECT_TRUE(suite["controllers"][0]["scenarios"][0]["job_id"].is_string());
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace servobench::client
