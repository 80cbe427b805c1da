// `servobench suite` in-process on tests/data/suite/suite.yaml (a short
// run, a kinematic scenario, a Monte Carlo of 3 trials) with two built-in
// controllers: every table line and JSON number is what `servobench run` /
// `servobench mc` give for the same scenario and controller (the aggregation
// rules of suite_command.h recomputed here from their JSON), and bad input
// stops everything before anything flies.
#include "servobench/client/suite_command.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "servobench/client/mc_command.h"
#include "servobench/client/run_command.h"
#include "files.h"
#include "test_paths.h"

namespace servobench::client {
namespace {

using nlohmann::json;
using servobench::testing::FreshDir;
using servobench::testing::ReadText;
using servobench::testing::SourceDir;

const std::filesystem::path kData = "tests/data/suite";

json ReadJson(const std::filesystem::path& p) {
  std::ifstream in(p);
  return json::parse(in);
}

std::vector<std::string> Tokens(const std::string& line) {
  std::istringstream in(line);
  std::vector<std::string> out;
  for (std::string t; in >> t;) out.push_back(t);
  return out;
}

// The table line of (scenario, controller), as tokens; empty when there is none.
std::vector<std::string> Row(const std::string& table, const std::string& scenario, const std::string& controller) {
  std::istringstream in(table);
  for (std::string line; std::getline(in, line);) {
    const std::vector<std::string> t = Tokens(line);
    if (t.size() >= 2 && t[0] == scenario && t[1] == controller) return t;
  }
  return {};
}

std::string Fixed(double x, int decimals) {
  char buffer[64];
  std::snprintf(buffer, sizeof buffer, "%.*f", decimals, x);
  return buffer;
}

// Nearest rank: the k-th smallest, k = ceil(n / 2).
double P50(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v.at(static_cast<std::size_t>(std::ceil(0.5 * static_cast<double>(v.size()))) - 1);
}

// What the suite must report for a run, from `servobench run --json`.
struct ExpectedRun {
  int vehicles = 0, converged = 0, settled = 0, never_settled = 0;
  double settle_p50 = NAN, steady_p50 = NAN, max_tilt = NAN;
  bool has_solver = false;
};
ExpectedRun FromRunJson(const json& m) {
  ExpectedRun e;
  std::vector<double> settle, steady;
  for (const json& v : m["vehicles"]) {
    ++e.vehicles;
    if (v["status"] == "converged") ++e.converged;
    for (const json& s : v["segments"]) {
      if (s["settle_time_s"].is_number()) {
        settle.push_back(s["settle_time_s"].get<double>());
      } else {
        ++e.never_settled;
      }
      if (s["steady_state_px"].is_number()) steady.push_back(s["steady_state_px"].get<double>());
    }
    const double tilt = v["max_tilt_deg"].get<double>();
    if (std::isnan(e.max_tilt) || tilt > e.max_tilt) e.max_tilt = tilt;
    if (v["solver"]["count"].get<int>() > 0) e.has_solver = true;
  }
  e.settled = static_cast<int>(settle.size());
  if (!settle.empty()) e.settle_p50 = P50(settle);
  if (!steady.empty()) e.steady_p50 = P50(steady);
  return e;
}

const json* Find(const json& suite, const std::string& controller, const std::string& scenario) {
  for (const json& c : suite["controllers"]) {
    if (c["controller"] != controller) continue;
    for (const json& s : c["scenarios"])
      if (s["scenario"] == scenario) return &s;
  }
  return nullptr;
}

void ExpectRunCell(const json& cell, const std::vector<std::string>& row, const ExpectedRun& e) {
  EXPECT_EQ(cell["kind"], "run");
  EXPECT_EQ(cell["vehicles"], e.vehicles);
  EXPECT_EQ(cell["successes"], e.converged);
  EXPECT_TRUE(cell["success_ci95"].is_null());
  EXPECT_EQ(cell["settle_count"], e.settled);
  EXPECT_EQ(cell["never_settled"], e.never_settled);
  EXPECT_EQ(cell["settle_p50_s"].get<double>(), e.settle_p50);
  EXPECT_EQ(cell["steady_state_p50_px"].get<double>(), e.steady_p50);
  EXPECT_EQ(cell["max_tilt_deg"].get<double>(), e.max_tilt);
  EXPECT_EQ(cell["solve_p99_us"].is_number(), e.has_solver) << cell.dump();
  // The printed row: scenario, controller, success, settle, steady, tilt, solve.
  ASSERT_EQ(row.size(), 7u);
  EXPECT_EQ(row[2], std::to_string(e.converged) + "/" + std::to_string(e.vehicles));
  EXPECT_EQ(row[3], Fixed(e.settle_p50, 2));
  EXPECT_EQ(row[4], server::CompactNumber(e.steady_p50));
  EXPECT_EQ(row[5], Fixed(e.max_tilt, 1));
  if (!e.has_solver) {
    EXPECT_EQ(row[6], "-");
  }
  const json& cells = cell["cells"];
  EXPECT_EQ(cells["success"], row[2]);
  EXPECT_EQ(cells["settle_p50_s"], row[3]);
  EXPECT_EQ(cells["steady_state_p50_px"], row[4]);
  EXPECT_EQ(cells["max_tilt_deg"], row[5]);
  EXPECT_EQ(cells["solve_p99_us"], row[6]);
}

void ExpectMcCell(const json& cell, const std::vector<std::string>& row, const json& variant, bool has_solver) {
  EXPECT_EQ(cell["kind"], "montecarlo");
  EXPECT_EQ(cell["trials"], variant["trials"]);
  EXPECT_EQ(cell["successes"], variant["successes"]);
  EXPECT_EQ(cell["success_ci95"], variant["success_ci95"]);
  EXPECT_EQ(cell["settle_p50_s"], variant["settle_time_s"]["p50"]);
  EXPECT_EQ(cell["never_settled"], variant["settle_time_s"]["non_finite"]);
  EXPECT_EQ(cell["steady_state_p50_px"], variant["steady_state_px"]["p50"]);
  EXPECT_EQ(cell["max_tilt_deg"], variant["max_tilt_deg"]["p50"]);
  EXPECT_EQ(cell["solve_p99_us"].is_number(), has_solver);
  // scenario, controller, "s/n", "[low,", "high]", settle, steady, tilt, solve
  ASSERT_EQ(row.size(), 9u);
  const std::vector<double> ci = variant["success_ci95"].get<std::vector<double>>();
  EXPECT_EQ(row[2], std::to_string(variant["successes"].get<int>()) + "/" + std::to_string(variant["trials"].get<int>()));
  std::string low = "[";  // built in steps: GCC 12 warns falsely (-Wrestrict) on "literal" + std::string
  low += Fixed(ci[0], 3);
  low += ",";
  EXPECT_EQ(row[3], low);
  EXPECT_EQ(row[4], Fixed(ci[1], 3) + "]");
  EXPECT_EQ(row[5], Fixed(variant["settle_time_s"]["p50"].get<double>(), 2));
  EXPECT_EQ(row[6], server::CompactNumber(variant["steady_state_px"]["p50"].get<double>()));
  EXPECT_EQ(row[7], Fixed(variant["max_tilt_deg"]["p50"].get<double>(), 1));
  if (!has_solver) {
    EXPECT_EQ(row[8], "-");
  }
  EXPECT_EQ(cell["cells"]["success"], row[2] + " " + row[3] + " " + row[4]);
  EXPECT_EQ(cell["cells"]["solve_p99_us"], row[8]);
}

class SuiteCliTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = FreshDir("suite_" + std::string(::testing::UnitTest::GetInstance()->current_test_info()->name()), true);
    std::filesystem::current_path(SourceDir());  // the suite's paths as a user types them
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }

  // `servobench run --json` of a scenario, with the vehicles' controller type replaced.
  json RunJson(const std::string& file, const std::string& from_type = "", const std::string& to_type = "") {
    std::filesystem::path scenario = kData / file;
    if (!from_type.empty()) {
      std::string text = ReadText(scenario);
      for (std::size_t at = 0; (at = text.find("type: " + from_type + "\n", at)) != std::string::npos;
           at += to_type.size())
        text.replace(at, from_type.size() + 6, "type: " + to_type);
      scenario = dir_ / ("as_" + to_type + "_" + file);
      std::ofstream(scenario) << text;
    }
    RunCommandOptions run;
    run.scenario = scenario;
    run.json = dir_ / (scenario.stem().string() + ".json");
    run.quiet = true;
    EXPECT_EQ(RunScenarioCommand(run), 0);
    return ReadJson(run.json);
  }

  std::filesystem::path dir_;
};

TEST_F(SuiteCliTest, InProcessGivesWhatRunAndMcGive) {
  SuiteCommandOptions options;
  options.suite = kData / "suite.yaml";
  options.json = dir_ / "suite.json";
  options.quiet = true;
  ::testing::internal::CaptureStdout();
  ::testing::internal::CaptureStderr();
  const int rc = SuiteCommand(options);
  const std::string table = ::testing::internal::GetCapturedStdout();
  const std::string progress = ::testing::internal::GetCapturedStderr();
  ASSERT_EQ(rc, 0) << table;
  EXPECT_EQ(progress, "");  // -q
  EXPECT_EQ(table.substr(0, table.find('\n')),
            "servobench suite test_suite (tests/data/suite/suite.yaml): 2 controller(s) x 3 scenario(s), in-process");
  const json suite = ReadJson(options.json);
  EXPECT_EQ(suite["suite"], "test_suite");
  EXPECT_TRUE(suite["server"].is_null());

  // The run, with each controller (the suite file's: ibvs_mpc, ibvs_pid).
  const ExpectedRun mpc = FromRunJson(RunJson("short_run.yaml"));
  const ExpectedRun pid = FromRunJson(RunJson("short_run.yaml", "ibvs_mpc", "ibvs_pid"));
  EXPECT_TRUE(mpc.has_solver);
  EXPECT_FALSE(pid.has_solver);
  EXPECT_GT(mpc.never_settled, 0);  // the data exercise the left-out count ...
  EXPECT_GT(mpc.settled, 1);        // ... and a p50 over several segments
  EXPECT_NE(mpc.max_tilt, pid.max_tilt);
  for (const auto& [controller, expected] : {std::pair{"ibvs_mpc", mpc}, std::pair{"ibvs_pid", pid}}) {
    SCOPED_TRACE(controller);
    const json* cell = Find(suite, controller, "short_run");
    ASSERT_NE(cell, nullptr) << suite.dump(1);
    EXPECT_TRUE((*cell)["job_id"].is_null());
    ExpectRunCell(*cell, Row(table, "short_run", controller), expected);
  }
  EXPECT_NE(table.find("never settled (left out of settle p50):\n  short_run / ibvs_mpc: " +
                       std::to_string(mpc.never_settled) + " of " + std::to_string(mpc.never_settled + mpc.settled) +
                       " segments\n"),
            std::string::npos)
      << table;

  // The kinematic scenario: once, under "(kinematic)", as `run` flies it.
  const json* kinematic = Find(suite, kKinematicController, "short_kinematic");
  ASSERT_NE(kinematic, nullptr);
  ExpectRunCell(*kinematic, Row(table, "short_kinematic", kKinematicController), FromRunJson(RunJson("short_kinematic.yaml")));
  EXPECT_EQ(Find(suite, "ibvs_mpc", "short_kinematic"), nullptr);
  EXPECT_TRUE(Row(table, "short_kinematic", "ibvs_mpc").empty());
  ASSERT_EQ(suite["controllers"].size(), 3u);
  EXPECT_EQ(suite["controllers"][2]["controller"], kKinematicController);
  EXPECT_TRUE(suite["controllers"][2]["type"].is_null());

  // The Monte Carlo: `servobench mc` on the file with its variants: the
  // first is the scenario as written (ibvs_mpc), the second merges
  // {type: ibvs_pid}; the suite's 3 trials (the file says 2).
  McCommandOptions mc;
  mc.scenario = kData / "short_mc.yaml";
  mc.trials = 3;
  mc.json = dir_ / "mc.json";
  mc.quiet = true;
  ::testing::internal::CaptureStderr();
  EXPECT_EQ(McCommand(mc), 0);
  ::testing::internal::GetCapturedStderr();
  const json summary = ReadJson(mc.json);
  ASSERT_EQ(summary["per_variant"].size(), 2u);
  EXPECT_EQ(summary["per_variant"][0]["trials"], 3);
  const json* mc_mpc = Find(suite, "ibvs_mpc", "mc");  // the suite's `name: mc`
  const json* mc_pid = Find(suite, "ibvs_pid", "mc");
  ASSERT_NE(mc_mpc, nullptr);
  ASSERT_NE(mc_pid, nullptr);
  {
    SCOPED_TRACE("mc ibvs_mpc");
    ExpectMcCell(*mc_mpc, Row(table, "mc", "ibvs_mpc"), summary["per_variant"][0], true);
  }
  {
    SCOPED_TRACE("mc ibvs_pid");
    ExpectMcCell(*mc_pid, Row(table, "mc", "ibvs_pid"), summary["per_variant"][1], false);
  }
  EXPECT_NE((*mc_mpc)["successes"], (*mc_pid)["successes"]);  // the controller made a difference
}

TEST_F(SuiteCliTest, ControllerOptionAndTrials) {
  SuiteCommandOptions options;
  options.suite = kData / "suite.yaml";
  options.controllers = {"ibvs_mpc_offset_free"};
  options.trials = 1;
  options.json = dir_ / "suite.json";
  ::testing::internal::CaptureStdout();
  ::testing::internal::CaptureStderr();
  const int rc = SuiteCommand(options);
  const std::string table = ::testing::internal::GetCapturedStdout();
  const std::string progress = ::testing::internal::GetCapturedStderr();
  ASSERT_EQ(rc, 0) << progress;
  // Progress without -q: one line per job (and the trials of the Monte Carlo).
  EXPECT_NE(progress.find("[1/3] short_run / ibvs_mpc_offset_free\n"), std::string::npos) << progress;
  EXPECT_NE(progress.find("[3/3] mc / ibvs_mpc_offset_free, 1 trials\n"), std::string::npos) << progress;
  const json suite = ReadJson(options.json);
  ASSERT_EQ(suite["controllers"].size(), 2u);  // the one given, and (kinematic)
  EXPECT_EQ(suite["controllers"][0]["controller"], "ibvs_mpc_offset_free");
  EXPECT_TRUE(suite["controllers"][0]["params"].is_null());
  const json* mc = Find(suite, "ibvs_mpc_offset_free", "mc");
  ASSERT_NE(mc, nullptr);
  EXPECT_EQ((*mc)["trials"], 1);
  EXPECT_EQ(Row(table, "short_run", "ibvs_mpc_offset_free").size(), 7u) << table;
  EXPECT_EQ(FromRunJson(RunJson("short_run.yaml", "ibvs_mpc", "ibvs_mpc_offset_free")).max_tilt,
            (*Find(suite, "ibvs_mpc_offset_free", "short_run"))["max_tilt_deg"].get<double>());
}

TEST_F(SuiteCliTest, BadInputIsReportedBeforeAnythingFlies) {
  auto run = [&](SuiteCommandOptions options, std::string* err) {
    options.quiet = true;
    options.json = dir_ / "never.json";
    ::testing::internal::CaptureStdout();
    ::testing::internal::CaptureStderr();
    const int rc = SuiteCommand(options);
    EXPECT_EQ(::testing::internal::GetCapturedStdout(), "");
    *err = ::testing::internal::GetCapturedStderr();
    EXPECT_FALSE(std::filesystem::exists(dir_ / "never.json"));
    return rc;
  };
  SuiteCommandOptions options;
  options.suite = kData / "suite.yaml";
  std::string err;

  // An unknown type and params a built-in does not take: the loader's
  // messages, prefixed with the controller and the scenario; all of them.
  options.controllers = {"ibvs_lqr", "ibvs_pid:{gain: 1}"};
  EXPECT_EQ(run(options, &err), 2);
  const std::string unknown = "vehicles[0].controller.type: unknown controller type 'ibvs_lqr'; registered: ";
  EXPECT_NE(err.find("error: controller ibvs_lqr, scenario tests/data/suite/short_run.yaml: " + unknown), std::string::npos)
      << err;
  EXPECT_NE(err.find("error: controller ibvs_lqr, scenario tests/data/suite/short_mc.yaml: trial 0: " + unknown),
            std::string::npos)
      << err;
  EXPECT_NE(err.find("error: controller ibvs_pid:{gain: 1}, scenario tests/data/suite/short_run.yaml: "
                     "vehicles[0].controller.params: the built-in type ibvs_pid takes no params;"),
            std::string::npos)
      << err;
  EXPECT_EQ(std::count(err.begin(), err.end(), '\n'), 4) << err;  // 2 controllers x 2 quadrotor scenarios

  // PARAMS that are not YAML.
  options.controllers = {"ibvs_pid:{gain: 1"};
  EXPECT_EQ(run(options, &err), 2);
  EXPECT_EQ(err,
            "error: --controller 'ibvs_pid:{gain: 1': params '{gain: 1': YAML syntax error at line 1, column 1: end of "
            "map flow not found\n");
  options.controllers = {"ibvs_pid", "ibvs_pid"};
  EXPECT_EQ(run(options, &err), 2);
  EXPECT_EQ(err, "error: --controller 'ibvs_pid' given twice\n");

  // trials: on a scenario that is no Monte Carlo.
  options.controllers.clear();
  const std::filesystem::path bad = dir_ / "bad_suite.yaml";
  std::ofstream(bad) << "controllers: [ibvs_mpc]\nscenarios:\n  - " << (SourceDir() / kData / "short_run.yaml").string()
                     << "\n  - {file: " << (SourceDir() / kData / "short_run.yaml").string() << ", trials: 5}\n"
                     << "  - missing.yaml\n";
  options.suite = bad;
  EXPECT_EQ(run(options, &err), 2);
  EXPECT_EQ(err, "error: " + bad.string() + ": scenarios[1].trials: only for a Monte Carlo scenario (one with a "
                 "montecarlo: section); " + (SourceDir() / kData / "short_run.yaml").string() + " has none\n" +
                 "error: " + bad.string() + ": scenarios[2]: cannot read '" + (dir_ / "missing.yaml").string() +
                 "': No such file or directory\n");

  // The suite file itself.
  std::ofstream(bad) << "controllers: [ibvs_mpc]\n";
  EXPECT_EQ(run(options, &err), 2);
  EXPECT_EQ(err, "error: " + bad.string() + ": scenarios: missing required field\n");
}

// --plugin: a plugin's type with PARAMS, as `servobench run --plugin` flies
// the scenario with that controller written in.
TEST_F(SuiteCliTest, PluginControllerWithParams) {
  const std::filesystem::path plugin =
      servobench::testing::BuildDir() / "examples" / "plugin_ibvs_pd" / "libservobench_ibvs_pd.so";
  SuiteCommandOptions options;
  options.suite = kData / "suite.yaml";
  options.plugins = {plugin};
  options.controllers = {"ibvs_pd:{gain: 0.8, kv: 3}"};
  options.trials = 1;
  options.json = dir_ / "suite.json";
  options.quiet = true;
  ::testing::internal::CaptureStdout();
  ::testing::internal::CaptureStderr();
  const int rc = SuiteCommand(options);
  const std::string table = ::testing::internal::GetCapturedStdout();
  const std::string err = ::testing::internal::GetCapturedStderr();
  ASSERT_EQ(rc, 0) << err;
  const json suite = ReadJson(options.json);
  EXPECT_EQ(suite["controllers"][0]["controller"], "ibvs_pd:{gain: 0.8, kv: 3}");
  EXPECT_EQ(suite["controllers"][0]["type"], "ibvs_pd");
  EXPECT_EQ(suite["controllers"][0]["params"], "{gain: 0.8, kv: 3}");
  const json* cell = Find(suite, "ibvs_pd:{gain: 0.8, kv: 3}", "short_run");
  ASSERT_NE(cell, nullptr) << suite.dump(1);

  // The same scenario with the controller written in, flown by `run --plugin`.
  std::string text = ReadText(kData / "short_run.yaml");
  for (std::size_t at = 0; (at = text.find("      type: ibvs_mpc\n", at)) != std::string::npos;)
    text.replace(at, 21, "      type: ibvs_pd\n      params: {gain: 0.8, kv: 3}\n");
  std::ofstream(dir_ / "pd.yaml") << text;
  RunCommandOptions run;
  run.scenario = dir_ / "pd.yaml";
  run.json = dir_ / "pd.json";
  run.quiet = true;
  run.plugins = {plugin};
  ASSERT_EQ(RunScenarioCommand(run), 0);
  const json metrics = ReadJson(run.json);
  ASSERT_EQ(metrics["vehicles"][0]["controller"], "ibvs_pd");
  // The row: the label has spaces, so the cells are the tokens after it.
  const std::string label = "ibvs_pd:{gain: 0.8, kv: 3}";
  std::vector<std::string> row;
  std::istringstream in(table);
  for (std::string line; std::getline(in, line);) {
    const std::size_t at = line.find(label);
    if (line.rfind("short_run ", 0) != 0 || at == std::string::npos) continue;
    row = {"short_run", label};
    for (const std::string& t : Tokens(line.substr(at + label.size()))) row.push_back(t);
  }
  ExpectRunCell(*cell, row, FromRunJson(metrics));
}

TEST(SuiteCellTest, Formats) {
  SuiteCell run;
  run.count = 5;
  run.successes = 4;
  run.settle_p50_s = 3.14159;
  run.steady_p50_px = 0.000412345;
  run.max_tilt_deg = 12.345;
  const SuiteCellText t = FormatCell(run);
  EXPECT_EQ(t.success, "4/5");
  EXPECT_EQ(t.settle, "3.14");
  EXPECT_EQ(t.steady, "0.000412");
  EXPECT_EQ(t.tilt, "12.3");
  EXPECT_EQ(t.solve, "-");
  SuiteCell mc;
  mc.montecarlo = true;
  mc.count = 200;
  mc.successes = 196;
  mc.ci_low = 0.94961;
  mc.ci_high = 0.99218;
  mc.solve_p99_us = 812.6;
  EXPECT_EQ(FormatCell(mc).success, "196/200 [0.950, 0.992]");
  EXPECT_EQ(FormatCell(mc).settle, "-");
  EXPECT_EQ(FormatCell(mc).steady, "-");
  EXPECT_EQ(FormatCell(mc).solve, "813");
}

}  // namespace
}  // namespace servobench::client
