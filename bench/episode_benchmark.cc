// The closed loop end to end (physics, camera, perception, IBVS, MPC,
// recording): wall time per run of a shipped scenario and its realtime
// factor. Run pinned, with repetitions, and read the medians:
//   taskset -c 0 ./build/bench/episode_benchmark --benchmark_repetitions=5 --benchmark_report_aggregates_only=true
// The 1-thread and 2-thread swarm rows show how far the worker pool scales
// (perception and control per vehicle, and the physics cells of at most 16
// vehicles, physics/world.h, all run on the pool).
#include <map>
#include <stdexcept>
#include <string>

#include <benchmark/benchmark.h>

#include "servobench/server/engine/episode.h"
#include "servobench/server/scenario/scenario.h"
#include "test_paths.h"

namespace {

using servobench::server::Scenario;

const Scenario& Shipped(const std::string& name) {
  static std::map<std::string, Scenario> cache;
  auto it = cache.find(name);
  if (it == cache.end()) {
    auto load = servobench::server::LoadScenarioFile(servobench::testing::SourceDir() / "scenarios" / name);
    if (!load.scenario) throw std::runtime_error(load.error);
    it = cache.emplace(name, std::move(*load.scenario)).first;
  }
  return it->second;
}

void RunScenario(benchmark::State& state, const std::string& name, double duration_scale) {
  Scenario scenario = Shipped(name);
  for (auto& v : scenario.vehicles) {
    for (auto& m : v.mission) m.duration_s *= duration_scale;
  }
  servobench::server::EpisodeOptions options;
  options.threads = static_cast<int>(state.range(0));
  double sim_s = 0.0;
  double loop_s = 0.0;
  double worker_s = 0.0;  // wall time times workers
  double wait_s = 0.0;
  for (auto _ : state) {
    const auto run = servobench::server::RunEpisode(scenario, options);
    if (!run) {
      state.SkipWithError(run.error().message.c_str());
      return;
    }
    const servobench::server::EpisodeRecording& rec = *run;
    sim_s += rec.sim_time_s;
    loop_s += rec.wall_time_s;
    worker_s += rec.wall_time_s * rec.threads;
    wait_s += rec.pool_wait_s;
    benchmark::DoNotOptimize(rec.vehicles.data());
  }
  state.counters["realtime_factor"] = sim_s / loop_s;  // loop only, as in the metrics JSON
  state.counters["vehicles"] = static_cast<double>(scenario.vehicles.size());
  const double vehicle_ticks = sim_s / scenario.world.control_period_s * static_cast<double>(scenario.vehicles.size());
  state.counters["us_per_vehicle_tick"] = 1e6 * loop_s / vehicle_ticks;  // wall time of the loop
  // Share of the workers' time spent waiting at the end of a tick (zero on one thread).
  state.counters["wait_pct"] = 100.0 * wait_s / worker_s;
}

void BM_PaperSim(benchmark::State& state) { RunScenario(state, "paper_sim.yaml", 1.0); }
void BM_MultiVehicle(benchmark::State& state) { RunScenario(state, "multi_vehicle.yaml", 1.0); }
// A tenth of the swarm's mission (6.5 s simulated) keeps a repetition short.
void BM_Swarm100(benchmark::State& state) { RunScenario(state, "swarm_100.yaml", 0.1); }
// A tenth of swarm_1000's mission: 1 s simulated, 1000 vehicle-ticks per tick.
void BM_Swarm1000(benchmark::State& state) { RunScenario(state, "swarm_1000.yaml", 0.1); }

BENCHMARK(BM_PaperSim)->Arg(1)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_MultiVehicle)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_Swarm100)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_Swarm1000)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace

BENCHMARK_MAIN();
