// Identification speed (a 60 s log at 100 Hz in <= 1 s on one
// core). The log comes from the tests' independent simulator
// (tests/estimation/simulated_flight.h): paper_real's vehicle, multisine and
// step excitation, paper_real's sensor noise. Ceres runs single-threaded.
#include <benchmark/benchmark.h>

#include "servobench/estimation/identification.h"
#include "simulated_flight.h"

namespace {

namespace se = servobench::estimation;

void BM_Identify(benchmark::State& st) {
  servobench::testing::Truth truth;
  servobench::testing::Flight flight;
  flight.duration_s = static_cast<double>(st.range(0));
  const se::FlightLog log = servobench::testing::Simulate(truth, flight);
  se::IdentificationOptions options;
  options.mass_kg = truth.mass_kg;
  int solves = 0, iterations = 0;
  for (auto _ : st) {
    const se::IdentificationResult r = se::Identify(log, options);
    if (!r.ok()) st.SkipWithError(r.message.c_str());
    solves = r.solves;
    iterations = r.iterations;
    benchmark::DoNotOptimize(r.parameters.data());
  }
  st.counters["rows"] = static_cast<double>(log.samples.size());
  st.counters["solves"] = solves;
  st.counters["iterations"] = iterations;
}
BENCHMARK(BM_Identify)->Arg(15)->Arg(60)->Unit(benchmark::kMillisecond)->MinTime(2.0);

}  // namespace

BENCHMARK_MAIN();
