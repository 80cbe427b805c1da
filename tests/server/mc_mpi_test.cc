// servobench-mc under `mpirun -n 2` gives the same Monte Carlo summary as
// the single-process runner (every field but those that measure the
// machine: wall time, throughput, solve-time quantiles).
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "servobench/server/report/metrics_json.h"
#include "servobench/server/engine/mc_runner.h"
#include "servobench/server/scenario/montecarlo.h"
#include "test_paths.h"

namespace servobench::server {
namespace {

using nlohmann::json;

// Drops every key that measures the machine, at any depth.
json WithoutMachineFields(json j) {
  if (j.is_object()) {
    json out = json::object();
    for (auto it = j.begin(); it != j.end(); ++it) {
      const std::string& k = it.key();
      if (k.find("solve") != std::string::npos || k.find("wall") != std::string::npos ||
          k.find("per_second") != std::string::npos) {
        continue;
      }
      out[k] = WithoutMachineFields(it.value());
    }
    return out;
  }
  if (j.is_array()) {
    json out = json::array();
    for (const auto& e : j) out.push_back(WithoutMachineFields(e));
    return out;
  }
  return j;
}

TEST(McMpiTest, TwoRanksGiveTheSingleProcessSummary) {
  const std::string scenario = (servobench::testing::SourceDir() / "scenarios/mc_robustness.yaml").string();
  const auto dir = std::filesystem::temp_directory_path() / ("servobench_mc_mpi_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  const auto out = dir / "mpi.json";
  const int trials = 6;
  const std::string command = servobench::testing::CMakeCacheValue("MPIEXEC_EXECUTABLE") + " -n 2 --allow-run-as-root --oversubscribe " +
                              servobench::testing::BuiltExecutable("server/apps/servobench-mc") + " " + scenario + " --trials " + std::to_string(trials) +
                              " --quiet --json " + out.string() + " > " + (dir / "mpi.log").string() + " 2>&1";
  ASSERT_EQ(std::system(command.c_str()), 0) << command;
  std::ifstream in(out);
  const json mpi = json::parse(in);

  std::ifstream yaml_in(scenario);
  std::ostringstream yaml;
  yaml << yaml_in.rdbuf();
  MonteCarloLoad mc = ParseMonteCarlo(yaml.str());
  ASSERT_TRUE(mc.spec) << mc.error;
  McRunOptions options;
  options.trials = trials;
  options.jobs = 2;
  const McRunResult local = RunMonteCarlo(*mc.spec, mc.base_yaml, mpi["scenario"].get<std::string>(), options);
  EXPECT_EQ(WithoutMachineFields(mpi), WithoutMachineFields(ToJson(local.summary)));
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace servobench::server
