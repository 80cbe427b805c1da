// A suite file: the standard set `servobench suite` flies with each
// controller (schema: docs/suite.md; the default: scenarios/suites/default.yaml).
//
//   name: default                    # optional; default: the file stem
//   description: ...                 # optional
//   controllers:                     # flown when the command line names none (>= 1)
//     - ibvs_mpc                     # TYPE, or "TYPE:{params}" (quoted), or {type: TYPE, params: {...}}
//   scenarios:                       # >= 1, in table order
//     - ../paper_sim.yaml            # a file, relative to the suite file
//     - {file: ../mc_robustness.yaml, trials: 200, name: mc}
//
// Loading is strict like a scenario's: unknown keys and duplicate
// controllers are errors naming the path ("controllers[1]: ...").
#pragma once

#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "servobench/common/result.h"
#include "servobench/server/scenario/controller_override.h"

namespace servobench::server {

struct SuiteScenario {
  std::filesystem::path file;   // as resolved: relative names against the suite file's directory
  std::string name;             // `name:`; empty: the scenario's own name
  std::optional<int> trials;    // a Monte Carlo scenario's trials (default: its montecarlo.trials)
};

struct Suite {
  std::string name;
  std::string description;
  std::vector<ControllerChoice> controllers;
  std::vector<SuiteScenario> scenarios;
};

// Parses a suite; relative scenario files resolve against base_dir. Errors:
// "path: reason" (e.g. "scenarios[2].trials: must be >= 1, got 0").
[[nodiscard]] Result<Suite> ParseSuite(const std::string& yaml_text, const std::filesystem::path& base_dir,
                                       const std::string& default_name = "suite");
// Reads and parses a file (name defaults to its stem); errors are prefixed with the path.
[[nodiscard]] Result<Suite> LoadSuiteFile(const std::filesystem::path& path);

}  // namespace servobench::server
