#include "servobench/server/engine/mc_runner.h"

#include <algorithm>
#include <chrono>
#include <condition_variable>
#include <mutex>
#include <thread>

#include "servobench/server/engine/episode.h"
#include "servobench/server/engine/metrics.h"
#include "servobench/server/scenario/scenario.h"

namespace servobench::server {

namespace {

// A trial's scenario flown for its metrics only (computed online, no time
// series kept), or why it cannot fly.
Result<RunMetrics> FlyTrial(const std::string& yaml, RemoteControllers* remote) {
  ScenarioLoad load = ParseScenario(yaml);
  if (!load.scenario) return Error(load.error);
  RunMetrics metrics;
  EpisodeOptions episode;
  episode.threads = 1;
  episode.remote = remote;
  episode.metrics = &metrics;
  episode.keep_series = false;
  if (const Result<EpisodeRecording> run = RunEpisode(*load.scenario, episode); !run) return run.error();
  return metrics;
}

// A trial that did not fly: status "error" and why.
TrialOutcome ErrorOutcome(int trial, int variant, std::uint64_t seed, const std::string& reason) {
  TrialOutcome outcome;
  outcome.trial = trial;
  outcome.variant = variant;
  outcome.seed = seed;
  outcome.status = "error";
  outcome.reason = reason;
  return outcome;
}

}  // namespace

TrialOutcome RunTrial(const MonteCarloSpec& spec, const std::string& base_yaml, int trial, int variant,
                      RemoteControllers* remote) {
  const Result<TrialScenario> expanded = ExpandTrial(spec, base_yaml, trial, variant);
  if (!expanded) return ErrorOutcome(trial, variant, 0, expanded.error().message);
  const Result<RunMetrics> metrics = FlyTrial(expanded->yaml, remote);
  TrialOutcome outcome = metrics ? OutcomeFromMetrics(*metrics, trial, variant, expanded->seed)
                                 : ErrorOutcome(trial, variant, expanded->seed, metrics.error().message);
  for (const auto& s : expanded->sampled) outcome.sampled.emplace_back(s.path, s.value);
  return outcome;
}

McRunResult RunMonteCarlo(const MonteCarloSpec& spec, const std::string& base_yaml, const std::string& scenario_name,
                          const McRunOptions& options) {
  const int trials = options.trials.value_or(spec.trials);
  const int variants = std::max<int>(1, static_cast<int>(spec.variants.size()));
  std::vector<std::string> names;
  for (const auto& v : spec.variants) names.push_back(v.name);
  if (names.empty()) names.push_back("baseline");
  int jobs = options.jobs > 0 ? options.jobs : static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  if (options.remote) jobs = 1;  // one client connection: one trial at a time
  const int total = trials * variants;
  jobs = std::max(1, std::min(jobs, total));

  MonteCarloAccumulator accumulator(scenario_name, names, trials, AnalysisOf(spec));
  std::mutex mutex;
  std::condition_variable cv;
  int next = 0;
  int done = 0;
  int successes = 0;
  bool cancelled = false;
  const auto start = std::chrono::steady_clock::now();
  auto worker = [&] {
    for (;;) {
      int item = 0;
      {
        std::lock_guard<std::mutex> lock(mutex);
        if (next >= total || cancelled) return;
        if (options.cancel != nullptr && options.cancel->load()) {
          cancelled = true;
          return;
        }
        item = next++;
      }
      // Trial-major order: all variants of a trial run close together.
      const int trial = options.first_trial + item / variants;
      const int variant = item % variants;
      RemoteControllers* remote = options.remote ? options.remote(trial, variant) : nullptr;
      TrialOutcome outcome = RunTrial(spec, base_yaml, trial, variant, remote);
      const bool ok = outcome.success;
      accumulator.Add(std::move(outcome));
      {
        std::lock_guard<std::mutex> lock(mutex);
        ++done;
        successes += ok ? 1 : 0;
      }
      cv.notify_one();
    }
  };
  // `jobs` workers; the calling thread only reports progress.
  std::vector<std::thread> threads;
  for (int j = 0; j < jobs; ++j) threads.emplace_back(worker);
  {
    std::unique_lock<std::mutex> lock(mutex);
    int reported = 0;
    while (done < total && !(cancelled && done == next)) {
      cv.wait_for(lock, std::chrono::milliseconds(200));
      if (options.progress && done != reported) {
        reported = done;
        const int d = done;
        const int s = successes;
        lock.unlock();
        options.progress(d, total, s);
        lock.lock();
      }
    }
  }
  for (auto& t : threads) t.join();
  McRunResult result;
  result.cancelled = cancelled;
  result.summary = accumulator.Summarize();
  result.summary.wall_time_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  result.summary.trials_per_second =
      result.summary.wall_time_s > 0 ? static_cast<double>(done) / result.summary.wall_time_s : 0.0;
  result.outcomes = accumulator.Outcomes();
  return result;
}

}  // namespace servobench::server
