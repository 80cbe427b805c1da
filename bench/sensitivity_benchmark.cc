// Speed of the sensitivity analysis of a Monte Carlo study (target: 10,000
// trials x 14 sampled fields, indices and bootstrap intervals of all four
// metrics, under 1 s on one core). The trials are synthetic outcomes
// shaped like mc_robustness's (14 fields; steady-state error that grows
// with |thrust_scale - 1| plus noise); only the analysis is timed, for one
// variant:
//   BM_RandomDesign    correlation ratios, 199 permutations, 200 bootstrap resamples
//   BM_SaltelliDesign  Sobol' indices of 625 base samples x 16 trials, 500 resamples
#include <benchmark/benchmark.h>

#include <cmath>
#include <random>
#include <string>
#include <vector>

#include "servobench/server/engine/mc_sensitivity.h"
#include "servobench/server/engine/mc_stats.h"
#include "servobench/server/scenario/saltelli_design.h"

namespace {

namespace ss = servobench::server;

constexpr int kFields = 14;
constexpr int kTrials = 10'000;

std::vector<std::string> FieldNames() {
  std::vector<std::string> names;
  for (int i = 0; i < kFields; ++i) names.push_back("vehicles[0].field_" + std::to_string(i));
  return names;
}

// One trial from its unit point u (field 0 plays the thrust mapping).
ss::TrialOutcome Outcome(int trial, const std::vector<double>& u, const std::vector<std::string>& names, double noise) {
  ss::TrialOutcome o;
  o.trial = trial;
  o.steady_state_px = 1.5 + 17.0 * std::fabs(2.0 * u[0] - 1.0) + 0.5 * u[1] + noise;
  o.settle_time_s = 8.0 + 2.0 * u[2] + 0.1 * noise;
  o.max_tilt_deg = 6.0 + u[3] * u[4] + 0.05 * noise;
  o.success = o.steady_state_px < 4.0;
  for (int i = 0; i < kFields; ++i) o.sampled.emplace_back(names[static_cast<std::size_t>(i)], u[static_cast<std::size_t>(i)]);
  return o;
}

void Run(benchmark::State& st, const std::vector<ss::TrialOutcome>& trials, const ss::McAnalysis& analysis) {
  std::vector<const ss::TrialOutcome*> pointers;
  for (const ss::TrialOutcome& o : trials) pointers.push_back(&o);
  for (auto _ : st) {
    const std::vector<ss::MetricSensitivity> r = ss::AnalyzeSensitivity(pointers, analysis, 0);
    benchmark::DoNotOptimize(r.data());
  }
  st.counters["trials"] = static_cast<double>(trials.size());
}

void BM_RandomDesign(benchmark::State& st) {
  const std::vector<std::string> names = FieldNames();
  std::mt19937_64 rng(1);
  auto uniform = [&] { return static_cast<double>(rng() >> 11) * 0x1.0p-53; };
  std::vector<ss::TrialOutcome> trials;
  for (int t = 0; t < kTrials; ++t) {
    std::vector<double> u(kFields);
    for (double& x : u) x = uniform();
    trials.push_back(Outcome(t, u, names, uniform()));
  }
  ss::McAnalysis analysis;
  analysis.parameters = names;
  Run(st, trials, analysis);
}
BENCHMARK(BM_RandomDesign)->Unit(benchmark::kMillisecond)->MinTime(2.0);

void BM_SaltelliDesign(benchmark::State& st) {
  const std::vector<std::string> names = FieldNames();
  const auto design = ss::SaltelliDesign::Create(kFields, 1);
  std::mt19937_64 rng(1);
  std::vector<ss::TrialOutcome> trials;
  for (int t = 0; t < kTrials; ++t) trials.push_back(Outcome(t, design->UnitPoint(t), names, static_cast<double>(rng() >> 11) * 0x1.0p-53));
  ss::McAnalysis analysis;
  analysis.design = ss::McDesign::kSobolSaltelli;
  analysis.parameters = names;
  Run(st, trials, analysis);
}
BENCHMARK(BM_SaltelliDesign)->Unit(benchmark::kMillisecond)->MinTime(2.0);

}  // namespace

BENCHMARK_MAIN();
