// `servobench run` and `servobench bench run`: load a scenario, run it
// in-process with the episode runner (server/episode.h), print the
// per-vehicle, per-segment table and write the requested files.
#pragma once

#include <cstdint>
#include <filesystem>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json_fwd.hpp>

namespace servobench::client {

struct RunCommandOptions {
  std::filesystem::path scenario;
  std::filesystem::path json;        // metrics JSON (empty: none)
  std::filesystem::path csv_dir;     // time series, one CSV per vehicle
  std::filesystem::path plots_dir;   // PNG plots
  std::filesystem::path video_dir;   // camera videos, one per vehicle (server/report/video.h)
  double video_rate_hz = 25.0;       // video frames per simulated second
  double video_scale = 1.0;          // video size relative to the camera image
  std::filesystem::path log;         // flight log CSV; several vehicles: <stem>_<vehicle><ext>
  std::optional<std::uint64_t> seed;
  std::optional<int> threads;
  std::optional<int> trial;          // a Monte Carlo scenario's trial I (its seed and sampled values)
  std::string variant;               // ... of this variant (default: the first)
  bool quiet = false;                // no table
  std::vector<std::filesystem::path> plugins;  // --plugin: loaded before the scenario is read (plugins.h)
};

// Returns the process exit code: 0 when the run completed (failed vehicles
// are results), 2 on bad input (message on stderr naming the field) or a
// plugin that does not load, 1 when an output cannot be written.
int RunScenarioCommand(const RunCommandOptions& options);

struct BenchRunOptions {
  std::filesystem::path scenario;
  int repeat = 3;
  std::optional<int> threads;
  std::filesystem::path json;
  std::vector<std::filesystem::path> plugins;
};
// Runs the scenario `repeat` times (same seed) and reports the fastest and
// median wall time of the loop and the realtime factor.
int BenchRunCommand(const BenchRunOptions& options);

// The progress of `run` on stderr ("LABEL: 12.3 / 80.0 s simulated"), a
// rewritten line on a terminal; empty (no progress) otherwise. For EpisodeOptions::progress.
std::function<void(double, double)> RunProgressPrinter(const std::string& label);

// Writes JSON (indented) to a file; false + a message on stderr naming the
// option and the path when it cannot.
bool WriteJsonFile(const std::filesystem::path& path, const nlohmann::json& json, const char* option = "--json");

}  // namespace servobench::client
