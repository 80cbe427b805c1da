#include "servobench/client/run_command.h"

#include <algorithm>
#include <cstdio>
#include <fstream>
#include <vector>

#include <unistd.h>

#include <nlohmann/json.hpp>

#include "servobench/client/mc_command.h"
#include "servobench/client/plugins.h"
#include "servobench/server/engine/episode.h"
#include "servobench/server/engine/metrics.h"
#include "servobench/server/report/outputs.h"
#include "servobench/server/scenario/scenario.h"
#include "servobench/server/report/metrics_json.h"
#include "servobench/server/report/tables.h"
#include "servobench/server/report/video.h"

namespace servobench::client {
namespace {

std::optional<server::Scenario> Load(const std::filesystem::path& path) {
  server::ScenarioLoad load = server::LoadScenarioFile(path);
  if (!load.scenario) {
    std::fprintf(stderr, "error: %s\n", load.error.c_str());  // the loader names the file
    return std::nullopt;
  }
  return std::move(load.scenario);
}


// The videos of a finished run, with progress on a terminal and one line per file.
bool WriteRunVideos(const server::EpisodeRecording& recording, const server::Scenario& scenario,
                    const RunCommandOptions& options) {
  const bool tty = isatty(STDERR_FILENO) != 0;
  const auto progress = [tty](std::int64_t done, std::int64_t total) {
    if (tty) std::fprintf(stderr, "\r  video: frame %lld / %lld", static_cast<long long>(done), static_cast<long long>(total));
    if (tty && done >= total) std::fprintf(stderr, "\r\033[K");
  };
  const server::VideoOptions video{options.video_rate_hz, options.video_scale};
  const auto files = server::WriteVideos(recording, scenario, video, options.video_dir, progress);
  if (!files) {
    std::fprintf(stderr, "error: %s\n", files.error().message.c_str());
    return false;
  }
  for (const server::VideoFile& f : *files) {
    std::fprintf(stderr, "video: %s: %s, %d frames, %dx%d, %s\n", f.vehicle.c_str(), f.path.string().c_str(), f.frames,
                 f.width_px, f.height_px, f.codec.c_str());
  }
  return true;
}

}  // namespace

// Progress on stderr while the loop runs: a rewritten line on a terminal,
// nothing otherwise (logs stay clean; the summary follows anyway).
std::function<void(double, double)> RunProgressPrinter(const std::string& label) {
  if (!isatty(STDERR_FILENO)) return {};
  return [label](double done_s, double total_s) {
    std::fprintf(stderr, "\r  %s: %.1f / %.1f s simulated (%3.0f%%)", label.c_str(), done_s, total_s,
                 100.0 * done_s / std::max(total_s, 1e-9));
    if (done_s >= total_s) std::fprintf(stderr, "\r\033[K");
  };
}

bool WriteJsonFile(const std::filesystem::path& path, const nlohmann::json& json, const char* option) {
  std::ofstream out(path);
  out << json.dump(2) << "\n";
  if (!out) {
    std::fprintf(stderr, "error: %s: cannot write '%s'\n", option, path.string().c_str());
    return false;
  }
  return true;
}

// Whether a YAML text has a top-level `montecarlo:` or `variants:` section.
bool HasMonteCarloSections(const std::filesystem::path& path) {
  std::ifstream in(path);
  std::string line;
  while (std::getline(in, line)) {
    if (line.rfind("montecarlo:", 0) == 0 || line.rfind("variants:", 0) == 0) return true;
  }
  return false;
}

int RunScenarioCommand(const RunCommandOptions& options) {
  if (const Status loaded = LoadPlugins(options.plugins); !loaded) {
    std::fprintf(stderr, "error: %s\n", loaded.error().message.c_str());
    return 2;
  }
  std::optional<server::Scenario> scenario;
  if (options.trial || HasMonteCarloSections(options.scenario)) {
    // A Monte Carlo scenario: its base, or exactly trial I of a variant.
    const Result<std::string> yaml = ScenarioTextForRun(options.scenario, options.trial, options.variant);
    if (!yaml) {
      std::fprintf(stderr, "error: %s\n", yaml.error().message.c_str());
      return 2;
    }
    server::ScenarioLoad load = server::ParseScenario(*yaml, options.scenario.parent_path());
    if (!load.scenario) {
      std::fprintf(stderr, "error: %s: %s\n", options.scenario.string().c_str(), load.error.c_str());
      return 2;
    }
    scenario = std::move(load.scenario);
  } else {
    scenario = Load(options.scenario);
  }
  if (!scenario) return 2;
  if (!options.video_dir.empty()) {
    // Bad video options or an unwritable directory fail before the run, not after it.
    const server::VideoOptions video{options.video_rate_hz, options.video_scale};
    if (const Status ok = server::CheckVideoOutput(video, options.video_dir); !ok) {
      std::fprintf(stderr, "error: %s\n", ok.error().message.c_str());
      return 2;
    }
  }

  server::EpisodeOptions episode_options;
  episode_options.seed = options.seed;
  episode_options.threads = options.threads;
  episode_options.progress = RunProgressPrinter(scenario->name);
  // Only the time-series outputs need the rows; the metrics are computed
  // online either way, so memory stays flat in flight time without them.
  episode_options.keep_series =
      !options.csv_dir.empty() || !options.plots_dir.empty() || !options.log.empty() || !options.video_dir.empty();
  server::RunMetrics metrics;
  episode_options.metrics = &metrics;
  const Result<server::EpisodeRecording> run = server::RunEpisode(*scenario, episode_options);
  if (!run) {
    std::fprintf(stderr, "error: %s: %s\n", options.scenario.string().c_str(), run.error().message.c_str());
    return 2;
  }
  const server::EpisodeRecording& recording = *run;
  if (!options.quiet) std::printf("%s", server::FormatTable(metrics).c_str());

  int rc = 0;
  if (!options.json.empty() && !WriteJsonFile(options.json, server::ToJson(metrics))) rc = 1;
  if (!options.csv_dir.empty()) {
    if (Status e = server::WriteTimeSeriesCsv(recording, options.csv_dir); !e) {
      std::fprintf(stderr, "error: --csv: %s\n", e.error().message.c_str());
      rc = 1;
    }
  }
  if (!options.log.empty()) {
    if (Status e = server::WriteFlightLogs(recording, options.log); !e) {
      std::fprintf(stderr, "error: --log: %s\n", e.error().message.c_str());
      rc = 1;
    }
  }
  if (!options.plots_dir.empty()) {
    if (Status e = server::WritePlots(recording, metrics, options.plots_dir); !e) {
      std::fprintf(stderr, "error: --plots: %s\n", e.error().message.c_str());
      rc = 1;
    }
  }
  if (!options.video_dir.empty() && !WriteRunVideos(recording, *scenario, options)) rc = 1;
  return rc;
}

int BenchRunCommand(const BenchRunOptions& options) {
  if (const Status loaded = LoadPlugins(options.plugins); !loaded) {
    std::fprintf(stderr, "error: %s\n", loaded.error().message.c_str());
    return 2;
  }
  std::optional<server::Scenario> scenario = Load(options.scenario);
  if (!scenario) return 2;
  server::EpisodeOptions episode_options;
  episode_options.threads = options.threads;
  std::vector<double> wall;
  double sim = 0.0;
  int threads = 1;
  std::vector<double> solver_p50;
  for (int r = 0; r < options.repeat; ++r) {
    if (isatty(STDERR_FILENO)) std::fprintf(stderr, "\r  run %d / %d", r + 1, options.repeat);
    const Result<server::EpisodeRecording> rec = server::RunEpisode(*scenario, episode_options);
    if (!rec) {
      std::fprintf(stderr, "error: %s: %s\n", options.scenario.string().c_str(), rec.error().message.c_str());
      return 2;
    }
    wall.push_back(rec->wall_time_s);
    sim = rec->sim_time_s;
    threads = rec->threads;
  }
  if (isatty(STDERR_FILENO)) std::fprintf(stderr, "\r\033[K");
  std::vector<double> sorted = wall;
  std::sort(sorted.begin(), sorted.end());
  const double fastest = sorted.front();
  const double median = sorted[sorted.size() / 2];
  const std::size_t vehicles = scenario->vehicles.size();
  std::printf("servobench bench run %s: %zu vehicle(s), %.1f s simulated, %d thread(s), %d repeat(s)\n",
              scenario->name.c_str(), vehicles, sim, threads, options.repeat);
  std::printf("  loop wall time: fastest %.3f s, median %.3f s\n", fastest, median);
  std::printf("  realtime factor: fastest %.1fx, median %.1fx  (%.2f us per vehicle-tick, fastest)\n", sim / fastest,
              sim / median, 1e6 * fastest / (sim / scenario->world.control_period_s) / static_cast<double>(vehicles));
  if (!options.json.empty()) {
    nlohmann::json j{{"scenario", scenario->name},       {"vehicles", vehicles},
                     {"sim_time_s", sim},                {"threads", threads},
                     {"repeat", options.repeat},         {"wall_time_s", {{"fastest", fastest}, {"median", median}}},
                     {"realtime_factor", {{"fastest", sim / fastest}, {"median", sim / median}}}};
    if (!WriteJsonFile(options.json, j)) return 1;
  }
  return 0;
}

}  // namespace servobench::client
