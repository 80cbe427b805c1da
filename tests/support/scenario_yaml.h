// Shared by the scenario loader's tests (tests/server/scenario*_test.cc) and
// the tests that fly shipped scenarios:
// loading YAML text that must load or must fail, and a minimal two-vehicle
// scenario to extend. Header-only: each test unit includes it once.
#pragma once

#include <filesystem>
#include <numbers>
#include <stdexcept>
#include <string>

#include <gtest/gtest.h>

#include "servobench/server/scenario/scenario.h"
#include "test_paths.h"

namespace servobench::server::scenario_testing {

inline constexpr double kPi = std::numbers::pi;

// SourceDir(), not __FILE__: a compiler cache with a base directory makes
// __FILE__ relative to the build tree.
inline std::filesystem::path ScenarioDir() { return servobench::testing::SourceDir() / "scenarios"; }

inline const char* const kShipped[] = {"paper_sim",  "paper_real",         "multi_vehicle",          "kinematic",
                                       "swarm_100", "identify_excitation", "paper_real_offset_free", "paper_sim_ltv",
                                       "ltv_fov", "paper_real_rendered", "detection_range",
                                       "iris_asymmetric", "swarm_1000"};

inline Scenario LoadOk(const std::string& yaml, const std::filesystem::path& base_dir = {}) {
  ScenarioLoad load = ParseScenario(yaml, base_dir);
  EXPECT_TRUE(load.scenario.has_value()) << load.error;
  if (!load.scenario) return Scenario{};
  return *load.scenario;
}

// The scenario file, which must load (a failure fails the test and throws,
// so the caller stops there).
inline Scenario LoadFileOk(const std::filesystem::path& path) {
  ScenarioLoad load = LoadScenarioFile(path);
  EXPECT_TRUE(load.scenario.has_value()) << load.error;
  if (!load.scenario) throw std::runtime_error(load.error);
  return *load.scenario;
}

inline std::string LoadError(const std::string& yaml, const std::filesystem::path& base_dir = {}) {
  ScenarioLoad load = ParseScenario(yaml, base_dir);
  EXPECT_FALSE(load.scenario.has_value()) << "expected an error for:\n" << yaml;
  return load.error;
}

// Two vehicles on one target; `v0` / `v1` are extra lines of each vehicle
// (indented 4 spaces), `top` extra top-level lines.
inline std::string Minimal(const std::string& v0 = "", const std::string& v1 = "", const std::string& top = "") {
  return "name: minimal\n" + top +
         "targets:\n"
         "  - {name: tag0, type: square, side_m: 0.3, position_m: [1.3, 0, 1.5]}\n"
         "mission:\n"
         "  - {duration_s: 5, goal: {distance_m: 1.3}}\n"
         "vehicles:\n"
         "  - name: a\n"
         "    target: tag0\n" +
         v0 +
         "  - name: b\n"
         "    target: tag0\n" +
         v1;
}


}  // namespace servobench::server::scenario_testing
